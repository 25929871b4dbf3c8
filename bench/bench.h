// bench.h: the `pony bench` suite: result records, the timing loop, peer figures, the registry.
//
// A benchmark times one workload (warm-up, then the median of repeated runs) and reports one
// figure beside a peer's: measured in the same session by a peer script when there is one (see
// bench/peers/torch_bench.py), otherwise a figure recorded on this machine kind (ANCHORS.md),
// marked "recorded". ratio is always value / peer_value; `better` says which direction wins
// ("lower" for times, "higher" for rates).
#pragma once
#include <algorithm>
#include <chrono>
#include <map>
#include <optional>
#include <string>
#include <vector>

namespace pony::bench {

struct Result {
  std::string name, unit, better;  // better: "lower" or "higher"
  double value = 0;
  std::string peer;                // who the peer is, e.g. "pytorch 2.15.0 2 threads"
  std::string peer_source;         // "measured" or "recorded"
  double peer_value = 0;
  double median_ms = 0, min_ms = 0;
  int reps = 0;
  std::string goal;                // e.g. ">= 250 GFLOP/s"
  std::optional<bool> goal_met;
  std::string note;
  std::map<std::string, double> extra;  // further figures (other peers, per-phase times)
  double ratio() const { return peer_value > 0 ? value / peer_value : 0; }
};

struct TimingOptions {
  int repeat = 0;            // > 0: exactly this many timed runs; 0: time-based
  double min_seconds = 0.5;  // time-based: run until this much time and min_reps runs
  int min_reps = 10;
  double warmup_seconds = 0.1;
  int warmup_reps = 3;
};

struct Timing {
  double median_s = 0, min_s = 0;
  int reps = 0;
};

// Runs fn() for warm-up, then times it run by run; returns the median and the minimum.
template <class F>
Timing time_runs(const TimingOptions& o, F&& fn) {
  using clock = std::chrono::steady_clock;
  auto secs = [](clock::time_point a, clock::time_point b) { return std::chrono::duration<double>(b - a).count(); };
  const auto w0 = clock::now();
  for (int i = 0; i < o.warmup_reps || secs(w0, clock::now()) < o.warmup_seconds; ++i) fn();
  std::vector<double> ts;
  double total = 0;
  const double cap = std::max(20.0 * o.min_seconds, 2.0);  // a stalled machine still finishes
  for (;;) {
    const auto t0 = clock::now();
    fn();
    const double dt = secs(t0, clock::now());
    ts.push_back(dt);
    total += dt;
    const int runs = static_cast<int>(ts.size());
    if (o.repeat > 0 ? runs >= o.repeat : (total >= o.min_seconds && runs >= o.min_reps) || total > cap) break;
  }
  std::sort(ts.begin(), ts.end());
  const size_t n = ts.size();
  Timing t;
  t.median_s = n % 2 ? ts[n / 2] : 0.5 * (ts[n / 2 - 1] + ts[n / 2]);
  t.min_s = ts.front();
  t.reps = static_cast<int>(n);
  return t;
}

// A figure from a peer script (one JSON line of its output).
struct PeerFigure {
  double value = 0;
  std::string unit, peer;
  double median_ms = 0, min_ms = 0;
};
using PeerFigures = std::map<std::string, PeerFigure>;

struct Context {
  TimingOptions timing;
  PeerFigures peers;   // empty when no peer script ran
  bool peers_ran = false;
  int threads = 1;
};

// The peer script shipped in bench/peers/ (located from this source tree), or "" when absent.
std::string default_peer_script();
// Runs `python script --threads T --only names ...` and collects its JSON lines. Throws
// pony::Error when the interpreter cannot be started; lines that are not JSON are ignored and a
// failing script yields what it printed before failing (messages go to *log).
PeerFigures run_peer_script(const std::string& python, const std::string& script, const std::vector<std::string>& names,
                            int threads, const TimingOptions& timing, std::string* log);

struct Benchmark {
  const char* name;
  const char* what;
  Result (*run)(const Context&);
};
const std::vector<Benchmark>& registry();

// Fills peer, peer_value and peer_source from the peer figure `key` when measured, else from the
// recorded figure.
void set_peer(Result& r, const Context& ctx, const std::string& key, const std::string& recorded_peer,
              double recorded_value);

// The benchmark bodies (bench_*.cpp).
Result bench_gemm_512(const Context& ctx);
Result bench_transformer_fwd_bwd(const Context& ctx);
Result bench_raster_fwd_bwd_256(const Context& ctx);
Result bench_dmtet_64(const Context& ctx);
Result bench_dmtet_128(const Context& ctx);
Result bench_tape_overhead(const Context& ctx);
Result bench_mlp_fwd_bwd(const Context& ctx);
Result bench_vit_s8_256(const Context& ctx);
Result bench_train_step_cpu(const Context& ctx);
Result bench_train_step_paper(const Context& ctx);
Result bench_animate(const Context& ctx);
Result bench_animate_finetune100(const Context& ctx);

}  // namespace pony::bench
