// bench_mpi.cpp: the MPI figures of `pony bench` (bench_mpi.h).
#include "bench_mpi.h"

#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include "autodiff/error.h"
#include "core/config/run_config.h"
#include "core/train/ponymation_step.h"

namespace pony::cli {

namespace {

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

}  // namespace

bool is_mpi_bench(const std::string& name) {
  for (const auto& b : kMpiBenches)
    if (name == b.name) return true;
  return false;
}

// Why an MPI figure cannot be measured here, or "".
std::string mpi_unavailable() {
  if (!train::mpi_built()) return "this build has no MPI (configure with PONY_MPI=ON and libopenmpi-dev)";
  if (find_mpirun().empty()) return "mpirun was not found (PATH or PONY_MPIRUN)";
  return "";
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

}  // namespace pony::cli
