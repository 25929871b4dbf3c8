// bench_command.cpp: `pony bench [--json] [NAME...] [--peer-python PATH] [--repeat N]`.
// Runs the suite of bench/bench.h and prints a table, or one JSON object per line with --json:
// {"name", "value", "unit", "better", "peer", "peer_value", "peer_source", "ratio", "goal",
//  "goal_met", "median_ms", "min_ms", "reps", "threads", ...}.
// The MPI figures (mpi_allreduce, mpi_step_overhead) live here, not in bench/, because they need
// more than one process: outside mpirun, mpi_allreduce re-launches this binary as
// `mpirun -np 2 pony bench --json mpi_allreduce` and reads the JSON line rank 0 prints (run under
// mpirun it measures directly, on the ranks it was given); mpi_step_overhead times `pony train
// --preset tiny` with 1 thread per rank, once alone and once as 2 ranks (weak scaling).
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <functional>
#include <nlohmann/json.hpp>
#include <string>

#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <memory>
#include <set>
#include <sstream>
#include <vector>

#include "autodiff/error.h"
#include "autodiff/thread_pool.h"
#include "bench/bench.h"
#include "cli.h"
#include "core/config/run_config.h"
#include "core/train/communicator.h"
#include "core/train/ponymation_step.h"

namespace pony::cli {

namespace {

struct MpiBench {
  const char* name;
  const char* what;
};
constexpr MpiBench kMpiBenches[] = {
    {"mpi_allreduce", "all-reduce of the cpu preset's gradient buffer, 2 ranks (runs mpirun)"},
    {"mpi_step_overhead", "tiny step time, 2 ranks x 1 thread vs 1 (weak scaling; runs mpirun)"},
};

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

bool is_mpi_bench(const std::string& name) {
  for (const auto& b : kMpiBenches)
    if (name == b.name) return true;
  return false;
}

// mpirun from PONY_MPIRUN or PATH, "" when absent.
std::string find_mpirun() {
  if (const char* e = std::getenv("PONY_MPIRUN")) return e;
  if (const char* path = std::getenv("PATH")) {
    std::stringstream ss(path);
    for (std::string dir; std::getline(ss, dir, ':');)
      for (const char* name : {"mpirun", "mpiexec"}) {
        const std::filesystem::path p = std::filesystem::path(dir) / name;
        if (!dir.empty() && ::access(p.c_str(), X_OK) == 0) return p.string();
      }
  }
  return "";
}

// Why an MPI figure cannot be measured here, or "".
std::string mpi_unavailable() {
  if (!train::mpi_built()) return "this build has no MPI (configure with PONY_MPI=ON and libopenmpi-dev)";
  if (find_mpirun().empty()) return "mpirun was not found (PATH or PONY_MPIRUN)";
  return "";
}

std::string mpirun_prefix(int ranks) {
  // --oversubscribe: 2 ranks on fewer cores; root needs Open MPI's explicit permission.
  std::string p = "OMPI_MCA_btl_vader_single_copy_mechanism=none " + find_mpirun() + " --oversubscribe";
  if (::geteuid() == 0) p += " --allow-run-as-root";
  return p + " -np " + std::to_string(ranks) + " ";
}

std::string self_exe() { return std::filesystem::read_symlink("/proc/self/exe").string(); }

// Runs a shell command and returns its stdout; throws naming the command when it fails.
std::string capture(const std::string& cmd) {
  FILE* f = ::popen(cmd.c_str(), "r");
  PONY_CHECK(f != nullptr, "bench: cannot run '", cmd, "'");
  std::string out;
  char buf[4096];
  for (size_t n; (n = std::fread(buf, 1, sizeof buf, f)) > 0;) out.append(buf, n);
  const int rc = ::pclose(f);
  PONY_CHECK(rc == 0, "bench: '", cmd, "' failed (status ", rc, "); its output:\n", out);
  return out;
}

bench::Result result_from_json(const nlohmann::json& j) {
  bench::Result r;
  r.name = j.value("name", "");
  r.value = j.value("value", 0.0);
  r.unit = j.value("unit", "");
  r.better = j.value("better", "");
  r.peer = j.value("peer", "");
  r.peer_value = j.value("peer_value", 0.0);
  r.peer_source = j.value("peer_source", "");
  r.median_ms = j.value("median_ms", 0.0);
  r.min_ms = j.value("min_ms", 0.0);
  r.reps = j.value("reps", 0);
  r.goal = j.value("goal", "");
  r.note = j.value("note", "");
  static const std::set<std::string> fields = {"value", "peer_value", "ratio", "median_ms", "min_ms", "reps", "threads"};
  for (const auto& [k, v] : j.items())
    if (v.is_number() && !fields.count(k)) r.extra[k] = v.get<double>();
  return r;
}

// mpi_allreduce on the ranks of `comm`: the sum of a buffer the size of the cpu preset's
// gradient (zeros, so repeated sums stay finite). Rank 0 decides when to stop and tells the
// others, so every rank makes the same number of calls. The peer is a memcpy of the same buffer
// in one process: the all-reduce can at best move that many bytes.
bench::Result measure_allreduce(const bench::Context& ctx, train::Communicator& comm) {
  const config::RunConfig cfg = config::preset_config("cpu");
  train::PonymationModel model(cfg, /*dino_tokens=*/false);
  const size_t n = model.params().grads().size();
  std::vector<float> buf(n, 0.0f), copy(n, 0.0f);
  using clock = std::chrono::steady_clock;
  for (int i = 0; i < 3; ++i) comm.allreduce_sum(buf);
  std::vector<double> ts;
  double total = 0;
  for (bool more = true; more;) {
    comm.barrier();
    const auto t0 = clock::now();
    comm.allreduce_sum(buf);
    const double dt = std::chrono::duration<double>(clock::now() - t0).count();
    ts.push_back(dt);
    total += dt;
    const int runs = int(ts.size());
    double go = ctx.timing.repeat > 0 ? (runs < ctx.timing.repeat ? 1 : 0)
                                      : ((total < ctx.timing.min_seconds || runs < ctx.timing.min_reps) && total < 60 ? 1 : 0);
    comm.broadcast(std::span<double>(&go, 1), 0);
    more = go > 0;
  }
  std::sort(ts.begin(), ts.end());
  const double median = ts.size() % 2 ? ts[ts.size() / 2] : 0.5 * (ts[ts.size() / 2 - 1] + ts[ts.size() / 2]);
  const double bytes = double(n) * sizeof(float);
  const bench::Timing mt = bench::time_runs(ctx.timing, [&] { std::copy(buf.begin(), buf.end(), copy.begin()); });
  bench::Result r;
  r.name = "mpi_allreduce";
  r.unit = "GB/s";
  r.better = "higher";
  r.value = bytes / median / 1e9;
  r.median_ms = median * 1e3;
  r.min_ms = ts.front() * 1e3;
  r.reps = int(ts.size());
  r.peer = "memcpy of the same buffer, 1 process";
  r.peer_source = "measured";
  r.peer_value = bytes / mt.median_s / 1e9;
  r.extra["ranks"] = comm.size();
  r.extra["gradient_floats"] = double(n);
  r.extra["gradient_mb"] = bytes / 1e6;
  // What each rank sends and receives in a ring all-reduce: 2 (N-1)/N of the buffer.
  r.extra["bus_gb_per_s"] = r.value * 2.0 * (comm.size() - 1) / comm.size();
  r.note = "MPI_Allreduce(MPI_SUM, float) of the cpu preset's gradient buffer; value = buffer bytes / median time";
  return r;
}

bench::Result run_allreduce(const bench::Context& ctx) {
  std::string cmd = mpirun_prefix(2) + self_exe() + " bench --json mpi_allreduce";
  if (ctx.timing.repeat > 0) cmd += " --repeat " + std::to_string(ctx.timing.repeat);
  cmd += " --min-time " + std::to_string(ctx.timing.min_seconds) + " 2>&1";
  const std::string out = capture(cmd);
  std::stringstream ss(out);
  for (std::string line; std::getline(ss, line);) {
    if (line.empty() || line[0] != '{') continue;
    const auto j = nlohmann::json::parse(line, nullptr, false);
    if (!j.is_discarded() && j.value("name", "") == "mpi_allreduce") return result_from_json(j);
  }
  throw_error("bench mpi_allreduce: the mpirun child printed no result; its output:\n", out);
}

// The median sec_per_iter of log.jsonl's steps after the first `skip`.
double median_step_seconds(const std::filesystem::path& log, int skip) {
  std::ifstream f(log);
  std::vector<double> v;
  for (std::string line; std::getline(f, line);) {
    const auto j = nlohmann::json::parse(line, nullptr, false);
    if (!j.is_discarded() && j.value("iter", 0) > skip) v.push_back(j.value("sec_per_iter", 0.0));
  }
  PONY_CHECK(!v.empty(), "bench mpi_step_overhead: ", log.string(), " holds no step after ", skip);
  std::sort(v.begin(), v.end());
  return v.size() % 2 ? v[v.size() / 2] : 0.5 * (v[v.size() / 2 - 1] + v[v.size() / 2]);
}

bench::Result run_step_overhead(const bench::Context& ctx) {
  namespace fs = std::filesystem;
  const fs::path dir = fs::temp_directory_path() / ("pony_bench_mpi_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir);
  struct Cleanup {
    fs::path d;
    ~Cleanup() {
      std::error_code ec;
      fs::remove_all(d, ec);
    }
  } cleanup{dir};
  const std::string exe = self_exe();
  capture(exe + " synth --sequences 2 --test-sequences 1 --frames 5 --size 32 --seed 2 --quiet --out " +
          (dir / "data").string() + " 2>&1");
  const int steps = 25, skip = 5, batch = 2;
  const std::string train = " train --preset tiny --data " + (dir / "data").string() + " --steps " +
                            std::to_string(steps) + " --batch-per-rank " + std::to_string(batch) + " --out ";
  capture("PONY_THREADS=1 " + exe + train + (dir / "one").string() + " 2>&1");
  capture("PONY_THREADS=1 " + mpirun_prefix(2) + exe + train + (dir / "two").string() + " 2>&1");
  const double t1 = median_step_seconds(dir / "one" / "log.jsonl", skip);
  const double t2 = median_step_seconds(dir / "two" / "log.jsonl", skip);
  bench::Result r;
  r.name = "mpi_step_overhead";
  r.unit = "%";
  r.better = "lower";
  r.value = (t2 / t1 - 1.0) * 100.0;
  r.median_ms = t2 * 1e3;
  r.min_ms = t2 * 1e3;
  r.reps = steps - skip;
  r.peer = "ideal weak scaling (0%)";
  r.peer_source = "recorded";
  r.peer_value = 0;
  r.extra["step_ms_1rank"] = t1 * 1e3;
  r.extra["step_ms_2ranks"] = t2 * 1e3;
  r.extra["batch_per_rank"] = batch;
  r.note = "pony train --preset tiny, 1 thread per rank, median sec_per_iter of steps 6-25 (rank 0's log); "
           "2 ranks train twice the clips per step";
  (void)ctx;
  return r;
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
