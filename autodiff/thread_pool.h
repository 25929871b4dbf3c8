// thread_pool.h: the library's one thread pool.
//
// Sized from PONY_THREADS, or the machine's hardware concurrency. parallel_for splits [begin, end)
// into at most size() contiguous chunks of at least `grain` items; when the range is a single
// chunk it runs inline on the caller, so small ops pay nothing. The caller thread runs chunks
// itself, and any chunk no worker has taken yet. Chunks are deterministic functions of (begin,
// end, grain, size()) (which thread runs one is not), so a computation whose chunks write
// disjoint outputs gives the same bits run to run.
// Idle workers spin briefly (PONY_SPIN_US, default 200 us) before they sleep, so the ops of a
// training step, which dispatch back to back, pay about a microsecond per parallel_for.
#pragma once
#include <atomic>
#include <condition_variable>
#include <cstdint>
#include <mutex>
#include <thread>
#include <vector>

namespace pony {

class ThreadPool {
 public:
  explicit ThreadPool(int threads);
  ~ThreadPool();
  ThreadPool(const ThreadPool&) = delete;
  ThreadPool& operator=(const ThreadPool&) = delete;

  static ThreadPool& global();
  int size() const { return static_cast<int>(workers_.size()) + 1; }

  // fn(chunk_begin, chunk_end) for each chunk. Nested calls from inside a chunk run inline.
  template <class F>
  void parallel_for(int64_t begin, int64_t end, int64_t grain, F&& fn) {
    const int64_t n = end - begin;
    if (n <= 0) return;
    int64_t chunks = num_chunks(n, grain);
    if (chunks <= 1 || in_worker_) {
      fn(begin, end);
      return;
    }
    auto tramp = [](void* ctx, int64_t b, int64_t e) { (*static_cast<F*>(ctx))(b, e); };
    run(begin, end, chunks, tramp, static_cast<void*>(&fn));
  }
  int64_t num_chunks(int64_t n, int64_t grain) const {
    if (grain < 1) grain = 1;
    int64_t c = n / grain;
    if (c > size()) c = size();
    return c < 1 ? 1 : c;
  }

 private:
  using Trampoline = void (*)(void*, int64_t, int64_t);
  void run(int64_t begin, int64_t end, int64_t chunks, Trampoline fn, void* ctx);
  void worker_loop(int index);
  void run_chunk(int64_t c);
  bool claim(int64_t* chunk);
  void run_claimed();
  void run_and_count(int64_t c);  // run chunk c and count it done

  std::vector<std::thread> workers_;
  // Dispatch is lock-free on the hot path. The caller publishes a job in work_ =
  // (sequence << 32) | (chunks << 16) | next_chunk; every participant, the caller included,
  // claims chunk indices from it by compare-and-swap until none is left, so a worker that is
  // asleep or descheduled delays nobody: the caller runs the chunks itself. pending_ counts
  // chunks not yet finished. Waking a sleeping thread costs tens of microseconds on a VM, so
  // idle workers spin for spin_ns_ before they sleep on the condition variables below.
  alignas(64) std::atomic<uint64_t> work_{0};
  alignas(64) std::atomic<int> pending_{0};
  std::atomic<int> sleepers_{0};          // workers blocked in wake_
  std::atomic<bool> caller_sleeping_{false};
  std::atomic<bool> stop_{false};
  std::mutex mu_;
  std::condition_variable wake_, done_;
  int64_t spin_ns_ = 0;
  // The job being run; written before work_ is published, read after a successful claim.
  Trampoline fn_ = nullptr;
  void* ctx_ = nullptr;
  int64_t begin_ = 0, end_ = 0, chunks_ = 0;
  static thread_local bool in_worker_;
};

// Number of threads the global pool uses (PONY_THREADS or hardware concurrency).
int default_thread_count();

}  // namespace pony
