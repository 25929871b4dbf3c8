// bench_command.cpp: `pony bench [--json] [NAME...] [--peer-python PATH] [--repeat N]`.
// Runs the suite of bench/bench.h and prints a table, or one JSON object per line with --json:
// {"name", "value", "unit", "better", "peer", "peer_value", "peer_source", "ratio", "goal",
//  "goal_met", "median_ms", "min_ms", "reps", "threads", ...}.
// The MPI figures are in bench_mpi.h.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <functional>
#include <nlohmann/json.hpp>
#include <string>

#include <memory>
#include <vector>

#include "autodiff/error.h"
#include "autodiff/thread_pool.h"
#include "bench/bench.h"
#include "bench_mpi.h"
#include "cli.h"
#include "core/train/communicator.h"

namespace pony::cli {

namespace {


void print_help() {
  std::printf(
      "usage: pony bench [--json] [NAME...] [--peer-python PATH] [--peer-script PATH]\n"
      "                  [--repeat N] [--min-time SECONDS] [--list]\n"
      "Runs the benchmarks (all, or the NAMEs given) and prints each figure beside a peer's.\n"
      "Each benchmark is warmed up, then timed run by run; the figure is the median run.\n"
      "  --json              one JSON object per line: name, value, unit, better (\"lower\" for\n"
      "                      times, \"higher\" for rates), peer, peer_value, peer_source\n"
      "                      (\"measured\" in this session or \"recorded\" on this machine kind),\n"
      "                      ratio = value / peer_value, goal, goal_met, median_ms, min_ms, reps\n"
      "  --peer-python PATH  measure the peers now: runs bench/peers/torch_bench.py with this\n"
      "                      Python (PyTorch; it also builds and runs the Eigen/OpenMP GEMM peer)\n"
      "  --peer-script PATH  another peer script printing the same JSON lines\n"
      "  --repeat N          exactly N timed runs per benchmark (default: time-based, at least\n"
      "                      --min-time seconds and 10 runs)\n"
      "  --min-time S        seconds of timed runs per benchmark (default 0.5)\n"
      "  --list              list the benchmarks\n"
      "Threads: PONY_THREADS (default: all cores); the peers use the same count.\n"
      "benchmarks:\n");
  for (const auto& b : bench::registry()) std::printf("  %-14s %s\n", b.name, b.what);
  for (const auto& b : kMpiBenches) std::printf("  %-14s %s\n", b.name, b.what);
}

std::string fmt(double v) {
  char buf[32];
  if (v != 0 && (std::fabs(v) >= 1e5 || std::fabs(v) < 1e-2)) std::snprintf(buf, sizeof buf, "%.3e", v);
  else std::snprintf(buf, sizeof buf, "%.3f", v);
  return buf;
}

nlohmann::ordered_json to_json(const bench::Result& r, int threads) {
  nlohmann::ordered_json j = {{"name", r.name},
                      {"value", r.value},
                      {"unit", r.unit},
                      {"better", r.better},
                      {"peer", r.peer},
                      {"peer_value", r.peer_value},
                      {"peer_source", r.peer_source},
                      {"ratio", r.ratio()},
                      {"goal", r.goal},
                      {"median_ms", r.median_ms},
                      {"min_ms", r.min_ms},
                      {"reps", r.reps},
                      {"threads", threads}};
  if (r.goal_met) j["goal_met"] = *r.goal_met;
  if (!r.note.empty()) j["note"] = r.note;
  for (const auto& [k, v] : r.extra) j[k] = v;
  return j;
}

// The 1-minute load average, or -1 where /proc/loadavg is missing: a busy machine makes every
// figure (ours and the peers') noisy, so each result carries it.
double load_average() {
  double v = -1;
  if (FILE* f = std::fopen("/proc/loadavg", "r")) {
    if (std::fscanf(f, "%lf", &v) != 1) v = -1;
    std::fclose(f);
  }
  return v;
}

}  // namespace

int bench_main(const std::vector<std::string>& argv) {
  if (help_requested(argv)) {
    print_help();
    return 0;
  }
  Args args(argv, {"json", "list"}, {"peer-python", "peer-script", "repeat", "min-time"}, "bench");
  const auto& reg = bench::registry();
  if (args.has("list")) {
    for (const auto& b : reg) std::printf("%s\n", b.name);
    for (const auto& b : kMpiBenches) std::printf("%s\n", b.name);
    return 0;
  }

  // Which benchmarks, validated before anything runs.
  std::vector<const bench::Benchmark*> chosen;
  std::vector<std::string> mpi_chosen;
  for (const auto& name : args.positional()) {
    if (is_mpi_bench(name)) {
      const std::string why = mpi_unavailable();
      PONY_CHECK(why.empty(), "bench ", name, ": ", why);
      if (std::find(mpi_chosen.begin(), mpi_chosen.end(), name) == mpi_chosen.end()) mpi_chosen.push_back(name);
      continue;
    }
    const bench::Benchmark* found = nullptr;
    for (const auto& b : reg)
      if (name == b.name) found = &b;
    if (!found) {
      std::string valid;
      for (const auto& b : reg) valid += std::string(valid.empty() ? "" : ", ") + b.name;
      for (const auto& b : kMpiBenches) valid += std::string(", ") + b.name;
      throw_error("unknown benchmark '", name, "'; valid names: ", valid);
    }
    bool dup = false;
    for (auto* c : chosen) dup = dup || c == found;
    if (!dup) chosen.push_back(found);
  }
  if (chosen.empty() && mpi_chosen.empty()) {
    for (const auto& b : reg) chosen.push_back(&b);
    // The whole suite includes the MPI figures where they can be measured.
    if (mpi_unavailable().empty())
      for (const auto& b : kMpiBenches) mpi_chosen.push_back(b.name);
  }

  bench::Context ctx;
  ctx.threads = ThreadPool::global().size();
  ctx.timing.repeat = args.get_int("repeat", 0);
  PONY_CHECK(ctx.timing.repeat >= 0, "--repeat must be >= 0, got ", ctx.timing.repeat);
  if (auto s = args.get("min-time")) {
    char* end = nullptr;
    ctx.timing.min_seconds = std::strtod(s->c_str(), &end);
    PONY_CHECK(end != s->c_str() && *end == '\0' && ctx.timing.min_seconds >= 0,
               "--min-time expects seconds >= 0, got '", *s, "'");
  }
  const bool json = args.has("json");

  // Under mpirun (the re-launch of run_allreduce, or a user's own): measure on these ranks.
  std::unique_ptr<train::Communicator> comm = train::make_communicator();
  if (comm->size() > 1) {
    PONY_CHECK(chosen.empty() && mpi_chosen == std::vector<std::string>{"mpi_allreduce"},
               "pony bench under mpirun measures mpi_allreduce only (run the others in one process)");
    bench::Result r = measure_allreduce(ctx, *comm);
    if (comm->root()) {
      if (json) std::printf("%s\n", to_json(r, ctx.threads).dump().c_str());
      else std::printf("%s %.3f %s (peer %s: %.3f)\n", r.name.c_str(), r.value, r.unit.c_str(), r.peer.c_str(),
                       r.peer_value);
    }
    return 0;
  }
  comm.reset();

  // Peers first, then ours: both figures come from the same minute of this machine's load.
  const auto python = args.get("peer-python");
  const auto script = args.get("peer-script");
  if (python || script) {
    std::vector<std::string> names;
    for (auto* c : chosen) names.push_back(c->name);
    std::string log;
    ctx.peers = bench::run_peer_script(python.value_or("python3"), script.value_or(bench::default_peer_script()), names,
                                       ctx.threads, ctx.timing, &log);
    ctx.peers_ran = true;
    if (!log.empty()) std::fprintf(stderr, "%s", log.c_str());
  }

  if (!json)
    std::printf("%-14s %12s %-8s %12s %-7s %8s  %-50s %s\n", "benchmark", "value", "unit", "peer_value", "better",
                "ratio", "peer", "goal");
  double worst_load = load_average();
  std::vector<std::function<bench::Result()>> runs;
  for (auto* b : chosen) runs.push_back([b, &ctx] { return b->run(ctx); });
  for (const auto& name : mpi_chosen) {
    if (name == "mpi_allreduce") runs.push_back([&ctx] { return run_allreduce(ctx); });
    else runs.push_back([&ctx] { return run_step_overhead(ctx); });
  }
  for (const auto& run_one : runs) {
    const double load = load_average();
    bench::Result r = run_one();
    if (load >= 0) r.extra["loadavg_1min"] = load;
    worst_load = std::max(worst_load, load);
    if (json) {
      std::printf("%s\n", to_json(r, ctx.threads).dump().c_str());
    } else {
      const std::string peer = r.peer + " (" + r.peer_source + ")";
      const std::string goal = r.goal + (r.goal_met ? (*r.goal_met ? ": met" : ": NOT met") : "");
      std::printf("%-14s %12s %-8s %12s %-7s %8.3f  %-50s %s\n", r.name.c_str(), fmt(r.value).c_str(), r.unit.c_str(),
                  fmt(r.peer_value).c_str(), r.better.c_str(), r.ratio(), peer.c_str(), goal.c_str());
    }
    std::fflush(stdout);
  }
  if (!json && worst_load > ctx.threads)
    std::printf("note: load average %.1f on %d threads while measuring; figures are noisy, compare ratios\n",
                worst_load, ctx.threads);
  return 0;
}

}  // namespace pony::cli
