// thread_pool.cpp: a fixed pool with a generation counter; see thread_pool.h.
#include "autodiff/thread_pool.h"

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

ThreadPool::ThreadPool(int threads) {
  if (threads < 1) threads = 1;
  for (int i = 1; i < threads; ++i) workers_.emplace_back([this, i] { worker_loop(i); });
}

ThreadPool::~ThreadPool() {
  {
    std::lock_guard<std::mutex> lk(mu_);
    stop_ = true;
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

void ThreadPool::run(int64_t begin, int64_t end, int64_t chunks, Trampoline fn, void* ctx) {
  // One job at a time; the caller holds the pool while its chunks run.
  static std::mutex job_mu;
  std::lock_guard<std::mutex> job(job_mu);
  {
    std::lock_guard<std::mutex> lk(mu_);
    fn_ = fn;
    ctx_ = ctx;
    begin_ = begin;
    end_ = end;
    chunks_ = chunks;
    pending_ = static_cast<int>(chunks - 1);
    ++generation_;
  }
  wake_.notify_all();
  in_worker_ = true;
  run_chunk(0);
  in_worker_ = false;
  std::unique_lock<std::mutex> lk(mu_);
  done_.wait(lk, [this] { return pending_ == 0; });
}

void ThreadPool::worker_loop(int index) {
  in_worker_ = true;
  uint64_t seen = 0;
  for (;;) {
    int64_t chunk = -1;
    {
      std::unique_lock<std::mutex> lk(mu_);
      wake_.wait(lk, [&] { return stop_ || generation_ != seen; });
      if (stop_) return;
      seen = generation_;
      if (index < chunks_) chunk = index;
    }
    if (chunk < 0) continue;
    run_chunk(chunk);
    std::lock_guard<std::mutex> lk(mu_);
    if (--pending_ == 0) done_.notify_all();
  }
}

}  // namespace pony
