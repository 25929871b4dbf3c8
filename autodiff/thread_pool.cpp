// thread_pool.cpp: a fixed pool; a job is published in one atomic word from which every
// participant claims chunks, and idle workers spin on it for a while before sleeping; see
// thread_pool.h.
#include "autodiff/thread_pool.h"

#include <chrono>
#include <cstdlib>
#include <string>

#include "autodiff/error.h"

namespace pony {

thread_local bool ThreadPool::in_worker_ = false;

int default_thread_count() {
  if (const char* env = std::getenv("PONY_THREADS")) {
    char* end = nullptr;
    long v = std::strtol(env, &end, 10);
    PONY_CHECK(end != env && *end == '\0' && v >= 1 && v <= 1024, "PONY_THREADS: expected an integer in [1, 1024], got '",
               env, "'");
    return static_cast<int>(v);
  }
  unsigned hw = std::thread::hardware_concurrency();
  return hw == 0 ? 1 : static_cast<int>(hw);
}

ThreadPool& ThreadPool::global() {
  static ThreadPool pool(default_thread_count());
  return pool;
}

namespace {

inline void cpu_relax() {
#if defined(__x86_64__) || defined(__i386__)
  __builtin_ia32_pause();
#elif defined(__aarch64__)
  asm volatile("yield");
#endif
}

inline int64_t now_ns() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::steady_clock::now().time_since_epoch())
      .count();
}

// Spins until pred() holds or budget_ns passes; returns pred(). The clock is read every few
// pauses only (a pause is ~10-40 ns, a clock read ~20 ns).
template <class P>
bool spin_until(P&& pred, int64_t budget_ns, bool yield = false) {
  if (pred()) return true;
  if (budget_ns <= 0) return false;
  const int64_t t0 = now_ns();
  for (;;) {
    for (int i = 0; i < 16; ++i) {
      if (yield) std::this_thread::yield(); else cpu_relax();
      if (pred()) return true;
    }
    if (now_ns() - t0 > budget_ns) return pred();
  }
}

int64_t spin_budget_ns() {
  if (const char* env = std::getenv("PONY_SPIN_US")) {
    char* end = nullptr;
    long v = std::strtol(env, &end, 10);
    PONY_CHECK(end != env && *end == '\0' && v >= 0 && v <= 1000000,
               "PONY_SPIN_US: expected an integer in [0, 1000000], got '", env, "'");
    return int64_t(v) * 1000;
  }
  return 200 * 1000;
}

// work_ = (sequence << 32) | (chunks << 16) | next chunk to claim; chunks <= size() <= 1024.
constexpr int kSeqShift = 32, kChunksShift = 16;
constexpr uint64_t kField = 0xFFFF;
// After its own chunks the caller waits for those that workers took: pause-spin for spin_ns_,
// then yield (so a descheduled worker sharing this core can run) for this long, then sleep.
constexpr int64_t kCallerYieldNs = 2'000'000;

}  // namespace

ThreadPool::ThreadPool(int threads) : spin_ns_(spin_budget_ns()) {
  if (threads < 1) threads = 1;
  if (threads > 1024) threads = 1024;  // chunk counts must fit 16 bits of work_
  for (int i = 1; i < threads; ++i) workers_.emplace_back([this, i] { worker_loop(i); });
}

ThreadPool::~ThreadPool() {
  {
    std::lock_guard<std::mutex> lk(mu_);
    stop_.store(true);
  }
  wake_.notify_all();
  for (auto& t : workers_) t.join();
}

void ThreadPool::run_chunk(int64_t c) {
  const int64_t n = end_ - begin_;
  const int64_t b = begin_ + n * c / chunks_;
  const int64_t e = begin_ + n * (c + 1) / chunks_;
  fn_(ctx_, b, e);
}

bool ThreadPool::claim(int64_t* chunk) {
  uint64_t w = work_.load(std::memory_order_acquire);
  for (;;) {
    const uint64_t next = w & kField, chunks = (w >> kChunksShift) & kField;
    if (next >= chunks) return false;
    // acq_rel: the claim synchronises with the caller's publication, so the job fields read in
    // run_chunk are this job's (the caller cannot publish another before this chunk finishes).
    if (work_.compare_exchange_weak(w, w + 1, std::memory_order_acq_rel, std::memory_order_acquire)) {
      *chunk = static_cast<int64_t>(next);
      return true;
    }
  }
}

void ThreadPool::run_and_count(int64_t c) {
  run_chunk(c);
  // seq_cst pairs with the caller's store of caller_sleeping_ (a Dekker handshake): either the
  // caller sees pending_ == 0 before sleeping or we see it asleep and wake it.
  if (pending_.fetch_sub(1) == 1 && caller_sleeping_.load()) {
    std::lock_guard<std::mutex> lk(mu_);
    done_.notify_all();
  }
}

void ThreadPool::run_claimed() {
  int64_t c;
  while (claim(&c)) run_and_count(c);
}

void ThreadPool::run(int64_t begin, int64_t end, int64_t chunks, Trampoline fn, void* ctx) {
  // One job at a time; the caller holds the pool while its chunks run.
  static std::mutex job_mu;
  std::lock_guard<std::mutex> job(job_mu);
  fn_ = fn;
  ctx_ = ctx;
  begin_ = begin;
  end_ = end;
  chunks_ = chunks;
  pending_.store(static_cast<int>(chunks), std::memory_order_relaxed);
  const uint64_t seq = (work_.load(std::memory_order_relaxed) >> kSeqShift) + 1;
  // Chunk 0 is the caller's, reserved before publication (next = 1): the caller always does its
  // share of its own job, even when it is preempted and spinning workers would take every chunk.
  work_.store((seq << kSeqShift) | (static_cast<uint64_t>(chunks) << kChunksShift) | 1);  // seq_cst: pairs with sleepers_
  if (sleepers_.load() > 0) {
    std::lock_guard<std::mutex> lk(mu_);
    wake_.notify_all();
  }
  in_worker_ = true;
  run_and_count(0);
  run_claimed();
  in_worker_ = false;
  auto done = [this] { return pending_.load(std::memory_order_acquire) == 0; };
  if (spin_until(done, spin_ns_) || spin_until(done, kCallerYieldNs, true)) return;
  std::unique_lock<std::mutex> lk(mu_);
  caller_sleeping_.store(true);
  done_.wait(lk, [this] { return pending_.load() == 0; });
  caller_sleeping_.store(false);
}

void ThreadPool::worker_loop(int) {
  in_worker_ = true;
  uint64_t seen = 0;  // sequence of the last job looked at; work_ starts at sequence 0
  auto fresh = [&] {
    return (work_.load(std::memory_order_acquire) >> kSeqShift) != seen || stop_.load(std::memory_order_relaxed);
  };
  for (;;) {
    if (!spin_until(fresh, spin_ns_)) {
      std::unique_lock<std::mutex> lk(mu_);
      sleepers_.fetch_add(1);  // seq_cst: pairs with the caller's store of work_
      wake_.wait(lk, [&] { return (work_.load() >> kSeqShift) != seen || stop_.load(); });
      sleepers_.fetch_sub(1);
    }
    if (stop_.load()) return;
    seen = work_.load(std::memory_order_acquire) >> kSeqShift;
    run_claimed();
  }
}

}  // namespace pony
