// thread_pool_test.cpp: ThreadPool::parallel_for covers every index exactly once in contiguous,
// deterministic chunks of at least `grain` items; nested calls run inline; several caller threads
// can share the pool; PONY_THREADS is parsed and validated.
#include <gtest/gtest.h>

#include <algorithm>
#include <atomic>
#include <cstdlib>
#include <memory>
#include <mutex>
#include <thread>
#include <utility>
#include <vector>

#include "autodiff/error.h"
#include "autodiff/thread_pool.h"

namespace {

using pony::ThreadPool;

struct Chunk {
  int64_t b, e;
  std::thread::id thread;
};

// Runs parallel_for(begin, begin + n, grain) and checks coverage and the chunking contract.
// Returns the chunks in order of their start.
std::vector<Chunk> run_and_check(ThreadPool& pool, int64_t begin, int64_t n, int64_t grain) {
  std::vector<std::atomic<int>> hits(static_cast<size_t>(n));
  for (auto& h : hits) h.store(0);
  std::mutex mu;
  std::vector<Chunk> chunks;
  pool.parallel_for(begin, begin + n, grain, [&](int64_t b, int64_t e) {
    for (int64_t i = b; i < e; ++i) hits[static_cast<size_t>(i - begin)].fetch_add(1);
    std::lock_guard<std::mutex> lk(mu);
    chunks.push_back({b, e, std::this_thread::get_id()});
  });
  for (int64_t i = 0; i < n; ++i)
    EXPECT_EQ(hits[static_cast<size_t>(i)].load(), 1)
        << "index " << begin + i << " with n=" << n << " grain=" << grain << " threads=" << pool.size();
  std::sort(chunks.begin(), chunks.end(), [](const Chunk& x, const Chunk& y) { return x.b < y.b; });
  if (n == 0) {
    EXPECT_TRUE(chunks.empty());
    return chunks;
  }
  EXPECT_LE(int64_t(chunks.size()), pool.size());
  EXPECT_EQ(int64_t(chunks.size()), pool.num_chunks(n, grain));
  EXPECT_EQ(chunks.front().b, begin);
  EXPECT_EQ(chunks.back().e, begin + n);
  for (size_t k = 0; k < chunks.size(); ++k) {
    if (k) {
      EXPECT_EQ(chunks[k].b, chunks[k - 1].e) << "chunks must be contiguous";
    }
    EXPECT_GT(chunks[k].e, chunks[k].b);
    if (chunks.size() > 1) {
      EXPECT_GE(chunks[k].e - chunks[k].b, grain) << "chunk smaller than grain";
    }
  }
  return chunks;
}

TEST(ThreadPool, CoversEveryIndexExactlyOnce) {
  for (int threads : {1, 2, 3, 4, 7}) {
    ThreadPool pool(threads);
    EXPECT_EQ(pool.size(), threads);
    for (int64_t n : {0, 1, 2, 3, 5, 7, 64, 1000, 4097, 100003})
      for (int64_t grain : {0, 1, 2, 7, 64, 1000, 1 << 20})
        for (int64_t begin : {0, 13}) run_and_check(pool, begin, n, grain);
  }
  // The global pool too (sized from PONY_THREADS or the machine).
  for (int64_t n : {1, 100, 65536}) run_and_check(ThreadPool::global(), 0, n, 16);
}

TEST(ThreadPool, SmallRangesRunInlineOnTheCaller) {
  ThreadPool pool(4);
  auto chunks = run_and_check(pool, 0, 100, 1000);
  ASSERT_EQ(chunks.size(), 1u);
  EXPECT_EQ(chunks[0].thread, std::this_thread::get_id());
  // With several chunks, the caller still takes one of them.
  chunks = run_and_check(pool, 0, 4000, 10);
  ASSERT_EQ(chunks.size(), 4u);
  EXPECT_TRUE(std::any_of(chunks.begin(), chunks.end(),
                          [](const Chunk& c) { return c.thread == std::this_thread::get_id(); }));
}

TEST(ThreadPool, ChunksAreDeterministic) {
  ThreadPool pool(3);
  const auto a = run_and_check(pool, 5, 10007, 100);
  for (int rep = 0; rep < 20; ++rep) {
    const auto b = run_and_check(pool, 5, 10007, 100);
    ASSERT_EQ(a.size(), b.size());
    for (size_t k = 0; k < a.size(); ++k) {
      EXPECT_EQ(a[k].b, b[k].b);
      EXPECT_EQ(a[k].e, b[k].e);
    }
  }
}

TEST(ThreadPool, NestedCallsRunInline) {
  ThreadPool pool(4);
  const int64_t n = 4000;
  std::vector<std::atomic<int>> hits(n * 8);
  for (auto& h : hits) h.store(0);
  std::atomic<int> inner_calls{0}, inner_off_thread{0};
  pool.parallel_for(0, n, 1, [&](int64_t b, int64_t e) {
    const auto me = std::this_thread::get_id();
    for (int64_t i = b; i < e; ++i) {
      // The inner range would split into 4 chunks if it were not nested.
      int calls = 0;
      pool.parallel_for(0, 8, 1, [&](int64_t ib, int64_t ie) {
        ++calls;
        if (std::this_thread::get_id() != me) inner_off_thread.fetch_add(1);
        EXPECT_EQ(ib, 0);
        EXPECT_EQ(ie, 8);
        for (int64_t j = ib; j < ie; ++j) hits[static_cast<size_t>(i * 8 + j)].fetch_add(1);
      });
      inner_calls.fetch_add(calls);
    }
  });
  EXPECT_EQ(inner_calls.load(), n) << "each nested parallel_for must be one inline call";
  EXPECT_EQ(inner_off_thread.load(), 0);
  for (auto& h : hits) ASSERT_EQ(h.load(), 1);
  // The pool is usable again after nesting.
  run_and_check(pool, 0, 1000, 1);
}

TEST(ThreadPool, SeveralCallerThreadsShareThePool) {
  ThreadPool pool(3);
  std::atomic<int> failures{0};
  auto caller = [&](int64_t n) {
    for (int rep = 0; rep < 50; ++rep) {
      std::vector<int> hits(static_cast<size_t>(n), 0);  // each chunk writes its own range
      pool.parallel_for(0, n, 8, [&](int64_t b, int64_t e) {
        for (int64_t i = b; i < e; ++i) ++hits[static_cast<size_t>(i)];
      });
      for (int h : hits)
        if (h != 1) failures.fetch_add(1);
    }
  };
  std::thread t1(caller, 1000), t2(caller, 777), t3(caller, 4096);
  t1.join();
  t2.join();
  t3.join();
  EXPECT_EQ(failures.load(), 0);
}

// Restores an environment variable when it goes out of scope.
class EnvGuard {
 public:
  explicit EnvGuard(const char* name) : name_(name) {
    if (const char* v = std::getenv(name)) saved_ = std::make_unique<std::string>(v);
  }
  ~EnvGuard() {
    if (saved_) setenv(name_, saved_->c_str(), 1);
    else unsetenv(name_);
  }

 private:
  const char* name_;
  std::unique_ptr<std::string> saved_;
};

TEST(ThreadPool, PonyThreadsIsParsedAndValidated) {
  EnvGuard guard("PONY_THREADS");
  setenv("PONY_THREADS", "3", 1);
  EXPECT_EQ(pony::default_thread_count(), 3);
  setenv("PONY_THREADS", "1", 1);
  EXPECT_EQ(pony::default_thread_count(), 1);
  for (const char* bad : {"0", "-2", "abc", "4x", "", "100000"}) {
    setenv("PONY_THREADS", bad, 1);
    try {
      pony::default_thread_count();
      ADD_FAILURE() << "PONY_THREADS='" << bad << "' accepted";
    } catch (const pony::Error& e) {
      EXPECT_NE(std::string(e.what()).find("PONY_THREADS"), std::string::npos) << e.what();
    }
  }
  unsetenv("PONY_THREADS");
  EXPECT_GE(pony::default_thread_count(), 1);
  EXPECT_EQ(pony::default_thread_count(), std::max(1, int(std::thread::hardware_concurrency())));
}

}  // namespace
