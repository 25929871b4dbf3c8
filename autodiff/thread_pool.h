// thread_pool.h: the library's one thread pool.
//
// Sized from PONY_THREADS, or the machine's hardware concurrency. parallel_for splits [begin, end)
// into at most size() contiguous chunks of at least `grain` items; when the range is a single
// chunk it runs inline on the caller, so small ops pay nothing. The caller thread takes a chunk
// itself. Chunks are deterministic functions of (begin, end, grain, size()), so a computation
// whose chunks write disjoint outputs gives the same bits run to run.
#pragma once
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

  std::vector<std::thread> workers_;
  std::mutex mu_;
  std::condition_variable wake_, done_;
  uint64_t generation_ = 0;
  int pending_ = 0;
  bool stop_ = false;
  // The job being run.
  Trampoline fn_ = nullptr;
  void* ctx_ = nullptr;
  int64_t begin_ = 0, end_ = 0, chunks_ = 0;
  static thread_local bool in_worker_;
};

// Number of threads the global pool uses (PONY_THREADS or hardware concurrency).
int default_thread_count();

}  // namespace pony
