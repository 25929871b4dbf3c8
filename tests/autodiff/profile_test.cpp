// profile_test.cpp: the step profiler of autodiff/profile.h on plain tapes (float build): records
// carry the part they were recorded under, a tape recorded under two scopes charges forward and
// backward time to exactly those two parts, the bins add up to the session's wall time, profiling
// changes no value or gradient bit, and scopes and sessions allocate nothing on the heap.
#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <cstdlib>
#include <cstring>
#include <new>
#include <vector>

#include "autodiff/ops_elementwise.h"
#include "autodiff/ops_linalg.h"
#include "autodiff/ops_reduce.h"
#include "autodiff/profile.h"
#include "autodiff/tape.h"
#include "autodiff/tensor.h"

namespace {
std::atomic<long> g_news{0};
}

void* operator new(std::size_t n) {
  g_news.fetch_add(1, std::memory_order_relaxed);
  if (void* p = std::malloc(n ? n : 1)) return p;
  throw std::bad_alloc();
}
void operator delete(void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }

using namespace pony;
using profile::Part;

namespace {

Tensor random_tensor(const Shape& s, uint64_t seed) {
  Rng rng(seed);
  Tensor t(s);
  for (int64_t i = 0; i < t.numel(); ++i) t[i] = real(rng.uniform(-1, 1));
  return t;
}

struct TwoLayer {
  Tensor w1 = random_tensor(Shape{96, 96}, 1), w2 = random_tensor(Shape{96, 8}, 2), x = random_tensor(Shape{256, 96}, 3);
  Tensor g1 = Tensor(Shape{96, 96}), g2 = Tensor(Shape{96, 8});

  // The first layer under kEncoder, the second and the loss under kShading.
  Var forward(Tape& tape) {
    profile::PartScope part(Part::kEncoder);
    Var h = tanh(matmul(tape.constant(x), tape.param(w1, g1)));
    part.switch_to(Part::kShading);
    return mean(square(matmul(h, tape.param(w2, g2))));
  }
  void step(Tape& tape) {
    tape.clear();
    std::memset(g1.data(), 0, sizeof(real) * size_t(g1.numel()));
    std::memset(g2.data(), 0, sizeof(real) * size_t(g2.numel()));
    tape.backward(forward(tape));
  }
};

}  // namespace

TEST(Profile, RecordsCarryTheirPart) {
  Tape tape;
  EXPECT_EQ(profile::current_part(), Part::kOther);
  Var a = tape.input(random_tensor(Shape{4}, 5));
  Var b, c;
  {
    profile::PartScope outer(Part::kSdf);
    b = mul(a, a);
    {
      profile::PartScope inner(Part::kLosses);
      c = add(b, a);
    }
    EXPECT_EQ(profile::current_part(), Part::kSdf);  // the inner scope gave the outer part back
  }
  Var d = sum(c);
  EXPECT_EQ(profile::current_part(), Part::kOther);
  EXPECT_EQ(tape.node(b.id).part, uint8_t(Part::kSdf));
  EXPECT_EQ(tape.node(c.id).part, uint8_t(Part::kLosses));
  EXPECT_EQ(tape.node(d.id).part, uint8_t(Part::kOther));
}

TEST(Profile, TwoScopesGiveTwoNonzeroParts) {
  TwoLayer net;
  Tape tape;
  net.step(tape);  // warm the arena
  profile::StepProfile prof;
  {
    profile::ProfileSession session(prof);
    net.step(tape);
  }
  for (Part p : {Part::kEncoder, Part::kShading}) {
    EXPECT_GT(prof.forward_ns[size_t(p)], 0) << profile::part_name(p);
    EXPECT_GT(prof.backward_ns[size_t(p)], 0) << profile::part_name(p);
  }
  // Parts that were never current get nothing, forward or backward.
  for (Part p : {Part::kViewpoint, Part::kSdf, Part::kDeform, Part::kRaster, Part::kLosses, Part::kOptimizer}) {
    EXPECT_EQ(prof.forward_ns[size_t(p)], 0) << profile::part_name(p);
    EXPECT_EQ(prof.backward_ns[size_t(p)], 0) << profile::part_name(p);
  }
  EXPECT_EQ(profile::current_part(), Part::kOther);
  EXPECT_EQ(profile::active_session(), nullptr);
}

// The bins partition the interval between the session's first and last clock reads, so their sum
// differs from a clock read just outside the session only by the two reads in between: well under
// a microsecond unless the thread is preempted right there. 2% + 0.2 ms covers such a preemption
// without hiding a lost or double-counted backward (which would be about half of the total here).
TEST(Profile, PartsAddUpToTheWallTime) {
  TwoLayer net;
  Tape tape;
  net.step(tape);
  for (int rep = 0; rep < 3; ++rep) {
    profile::StepProfile prof;
    const auto t0 = std::chrono::steady_clock::now();
    {
      profile::ProfileSession session(prof);
      for (int k = 0; k < 5; ++k) net.step(tape);
    }
    const double wall_ns = double(std::chrono::duration_cast<std::chrono::nanoseconds>(
                                      std::chrono::steady_clock::now() - t0).count());
    const double sum_ns = double(prof.total_ns());
    EXPECT_LE(sum_ns, wall_ns);
    EXPECT_NEAR(sum_ns, wall_ns, 0.02 * wall_ns + 2e5);
    EXPECT_GT(prof.backward_total_ns(), 0);
  }
}

TEST(Profile, ProfilingChangesNoBit) {
  TwoLayer off, on;
  Tape t_off, t_on;
  off.step(t_off);
  Var loss_off = off.forward(t_off);
  t_off.backward(loss_off);
  profile::StepProfile prof;
  on.step(t_on);
  Var loss_on;
  {
    profile::ProfileSession session(prof);
    loss_on = on.forward(t_on);
    t_on.backward(loss_on);
  }
  ASSERT_GT(prof.total_ns(), 0);
  const real a = loss_off.item(), b = loss_on.item();
  EXPECT_EQ(std::memcmp(&a, &b, sizeof a), 0);
  ASSERT_EQ(off.g1.numel(), on.g1.numel());
  EXPECT_EQ(std::memcmp(off.g1.data(), on.g1.data(), sizeof(real) * size_t(off.g1.numel())), 0);
  EXPECT_EQ(std::memcmp(off.g2.data(), on.g2.data(), sizeof(real) * size_t(off.g2.numel())), 0);
}

// A warm step allocates what it allocates (the ops' own workspaces, if any); scopes and an open
// session must not add to it.
TEST(Profile, ScopesAndSessionsDoNotAllocate) {
  TwoLayer net;
  Tape tape;
  net.step(tape);
  net.step(tape);
  const long before_off = g_news.load();
  net.step(tape);
  const long off = g_news.load() - before_off;
  profile::StepProfile prof;
  const long before_on = g_news.load();
  {
    profile::ProfileSession session(prof);
    net.step(tape);
  }
  EXPECT_EQ(g_news.load() - before_on, off) << "a session added heap allocations to a warm step";
  EXPECT_EQ(off, 0) << "a warm step with part scopes allocated";
}

TEST(Profile, BackwardThatThrowsRestoresThePart) {
  Tape tape;
  auto boom = [](Tape&, const Node&) { throw std::runtime_error("boom"); };
  Var a = tape.input(random_tensor(Shape{3}, 9));
  Var y;
  {
    profile::PartScope part(Part::kDeform);
    y = tape.record("boom", Shape{}, {a}, +boom);
  }
  profile::StepProfile prof;
  profile::ProfileSession session(prof);
  profile::PartScope caller(Part::kLosses);
  EXPECT_THROW(tape.backward(y), std::runtime_error);
  EXPECT_EQ(profile::current_part(), Part::kLosses);
  EXPECT_GT(prof.backward_ns[size_t(Part::kDeform)], 0);
  // Time after the failed sweep goes to the forward bins again.
  const int64_t bwd = prof.backward_total_ns();
  session.charge();
  EXPECT_EQ(prof.backward_total_ns(), bwd);
}
