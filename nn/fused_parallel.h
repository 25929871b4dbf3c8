// fused_parallel.h: how the fused ops spread a few coarse work units over the pool.
//
// ThreadPool::parallel_for cuts a range into at most one chunk per thread, fixed in advance; when
// a thread is late (descheduled, or waking up), the others wait for its chunk. run_units instead
// starts one claimer per thread and lets each pull unit indices from a shared counter until none
// is left, so a late thread simply takes fewer units. Units must write disjoint outputs; each
// unit's result does not depend on which thread ran it, so the bits are the same run to run and
// for any thread count.
#pragma once
#include <atomic>
#include <cstdint>

#include "autodiff/thread_pool.h"

namespace pony {

template <class F>
void run_units(int64_t units, F&& f) {
  ThreadPool& pool = ThreadPool::global();
  if (units <= 1 || pool.size() == 1) {
    for (int64_t u = 0; u < units; ++u) f(u);
    return;
  }
  std::atomic<int64_t> next{0};
  const int64_t claimers = std::min<int64_t>(units, pool.size());
  pool.parallel_for(0, claimers, 1, [&](int64_t, int64_t) {
    for (int64_t u; (u = next.fetch_add(1, std::memory_order_relaxed)) < units;) f(u);
  });
}

}  // namespace pony
