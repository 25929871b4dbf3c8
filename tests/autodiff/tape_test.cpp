// tape_test.cpp: tape semantics in the float build (pony::f32): reuse across steps without heap
// allocation, gradient accumulation into parameters, no-grad scopes, a 10^6-op chain, error
// messages, and lazily allocated gradients. Shapes are small and values hand-computable.
//
// This binary counts heap allocations (it replaces the global operator new and interposes glibc's
// aligned_alloc, which Tensor and Arena use), so the "no heap allocation once warm" promise of
// tape.h is measured, not assumed.
#include <dlfcn.h>
#include <gtest/gtest.h>

#include <atomic>
#include <cmath>
#include <cstdlib>
#include <functional>
#include <limits>
#include <new>
#include <string>
#include <vector>

#include "autodiff/error.h"
#include "autodiff/ops_elementwise.h"
#include "autodiff/ops_loss.h"
#include "autodiff/ops_reduce.h"
#include "autodiff/tape.h"
#include "autodiff/tensor.h"

namespace {
std::atomic<long> g_heap_allocations{0};
}

void* operator new(std::size_t n) {
  g_heap_allocations.fetch_add(1, std::memory_order_relaxed);
  if (void* p = std::malloc(n ? n : 1)) return p;
  throw std::bad_alloc();
}
void* operator new(std::size_t n, std::align_val_t a) {  // counted by aligned_alloc below
  const size_t al = static_cast<size_t>(a);
  if (void* p = std::aligned_alloc(al, ((n ? n : 1) + al - 1) / al * al)) return p;
  throw std::bad_alloc();
}
extern "C" void* aligned_alloc(size_t alignment, size_t n) {
  using Fn = void* (*)(size_t, size_t);
  static const Fn next = reinterpret_cast<Fn>(dlsym(RTLD_NEXT, "aligned_alloc"));
  g_heap_allocations.fetch_add(1, std::memory_order_relaxed);
  return next(alignment, n);
}
void operator delete(void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }
void operator delete(void* p, std::align_val_t) noexcept { std::free(p); }
void operator delete(void* p, std::size_t, std::align_val_t) noexcept { std::free(p); }

namespace {

using pony::NoGradGuard;
using pony::real;
using pony::Shape;
using pony::Tape;
using pony::Tensor;
using pony::Var;

std::vector<real> to_vec(const real* p, int64_t n) { return std::vector<real>(p, p + n); }

std::string error_of(const std::function<void()>& f) {
  try {
    f();
  } catch (const pony::Error& e) {
    return e.what();
  }
  return "<no pony::Error thrown>";
}

// One "training step" over parameters w [3,4], b [4] and a large parameter u (big enough that
// elementwise kernels go through the thread pool): forward, backward with a ones seed.
struct Model {
  Tensor w{Shape{3, 4}}, gw{Shape{3, 4}}, b{Shape{4}}, gb{Shape{4}};
  Tensor x{Shape{3, 4}};
  Tensor u{Shape{1 << 16}}, gu{Shape{1 << 16}};
  Tensor seed_small{Shape{3, 4}}, seed_big{Shape{1 << 16}};
  Model() {
    pony::Rng rng(7);
    w = Tensor::randn(w.shape(), rng);
    b = Tensor::randn(b.shape(), rng);
    x = Tensor::randn(x.shape(), rng);
    u = Tensor::uniform(u.shape(), rng, -1, 1);
    seed_small.fill(1);
    seed_big.fill(1);
  }
  // Returns the small output; the big branch is backpropagated too.
  Var step(Tape& t) {
    gw.fill(0);
    gb.fill(0);
    gu.fill(0);
    t.clear();
    Var W = t.param(w, gw), B = t.param(b, gb), X = t.constant(x), U = t.param(u, gu);
    Var y = pony::tanh(W * X + B) * W + pony::exp(B);
    Var z = pony::sigmoid(U * U) * real(3) + U;
    t.backward(z, seed_big.data());
    t.backward(y, seed_small.data());
    return y;
  }
};

TEST(Tape, ReuseAcrossStepsIsIdenticalAndAllocatesNothingOnceWarm) {
  Model m;
  Tape tape;
  const long heap_cold = g_heap_allocations.load();
  Var y1 = m.step(tape);
  EXPECT_GT(g_heap_allocations.load(), heap_cold) << "the allocation counter does not see the cold step";
  const auto v1 = to_vec(y1.data(), y1.numel());
  const auto gw1 = to_vec(m.gw.data(), m.gw.numel()), gb1 = to_vec(m.gb.data(), m.gb.numel());
  const auto gu1 = to_vec(m.gu.data(), m.gu.numel());
  const size_t nodes1 = tape.size();
  const size_t chunks1 = tape.arena().chunk_allocations();
  const size_t used1 = tape.arena().bytes_used();

  for (int rep = 2; rep <= 3; ++rep) {
    const long heap_before = g_heap_allocations.load();
    Var y = m.step(tape);
    const long heap_after = g_heap_allocations.load();
    EXPECT_EQ(heap_after - heap_before, 0) << "step " << rep << " allocated on the heap";
    EXPECT_EQ(tape.arena().chunk_allocations(), chunks1) << "step " << rep;
    EXPECT_EQ(tape.arena().bytes_used(), used1) << "step " << rep;
    EXPECT_EQ(tape.size(), nodes1);
    // Bit-identical values and gradients.
    EXPECT_EQ(to_vec(y.data(), y.numel()), v1);
    EXPECT_EQ(to_vec(m.gw.data(), m.gw.numel()), gw1);
    EXPECT_EQ(to_vec(m.gb.data(), m.gb.numel()), gb1);
    EXPECT_EQ(to_vec(m.gu.data(), m.gu.numel()), gu1);
  }
  // Sanity of the gradient itself: d/db of the sum of tanh(wx+b)*w + exp(b) over the 3 rows.
  for (int j = 0; j < 4; ++j) {
    double expect = 3 * std::exp(double(m.b[j]));  // exp(b) is broadcast over the 3 rows
    for (int i = 0; i < 3; ++i) {
      const double th = std::tanh(double(m.w[i * 4 + j]) * m.x[i * 4 + j] + m.b[j]);
      expect += (1 - th * th) * m.w[i * 4 + j];
    }
    EXPECT_NEAR(m.gb[j], expect, 1e-5 * std::max(1.0, std::abs(expect)));
  }
}

TEST(Tape, ParameterUsedTwiceAccumulatesIntoItsGradBuffer) {
  Tensor p(Shape{2}, {3, -2});
  Tensor gp(Shape{2}, {10, 20});  // the tape adds to what is there, it does not overwrite
  Tensor c(Shape{2}, {4, 0.5});
  Tape tape;
  Var P = tape.param(p, gp);
  // f = p*p + c*p: df/dp = 2p + c = {10, -3.5}.
  Var f = P * P + tape.constant(c) * P;
  const real seed[2] = {1, 1};
  tape.backward(f, seed);
  EXPECT_EQ(gp[0], real(10 + 10));
  EXPECT_EQ(gp[1], real(20 - 3.5));
  EXPECT_EQ(f.data()[0], real(9 + 12));
  EXPECT_EQ(f.data()[1], real(4 - 1));

  // Two separate leaves of the same parameter (a module calling param() twice) share the buffer.
  gp.fill(0);
  tape.clear();
  Var P1 = tape.param(p, gp), P2 = tape.param(p, gp);
  Var g = P1 * real(5) + P2 * P2 * P2;  // df/dp = 5 + 3p^2 = {32, 17}
  tape.backward(g, seed);
  EXPECT_EQ(gp[0], real(32));
  EXPECT_EQ(gp[1], real(17));

  // A second step without zeroing accumulates again.
  tape.clear();
  Var Q1 = tape.param(p, gp), Q2 = tape.param(p, gp);
  tape.backward(Q1 * real(5) + Q2 * Q2 * Q2, seed);
  EXPECT_EQ(gp[0], real(64));
  EXPECT_EQ(gp[1], real(34));

  // Scalar (0-dim) parameter used in three places, with the default seed.
  Tensor s(Shape{}, {real(1.5)}), gs(Shape{});
  tape.clear();
  Var S = tape.param(s, gs);
  Var h = S * S + S;  // dh/ds = 2s + 1 = 4
  tape.backward(h);
  EXPECT_EQ(gs.item(), real(4));
}

// pony::ParamGrad::kOverwrite (zero_grad(set_to_none=True)): the buffers start as junk, NaN included,
// and after backward hold exactly this tape's gradient; a second binding of the same buffers is
// the same leaf; a parameter no gradient reaches is zeroed. Binding the buffer with other values
// is an error, and an explicit kAccumulate binding still adds.
TEST(Tape, OverwriteParametersNeedNoZeroGrad) {
  Tensor p(Shape{2}, {3, -2}), q(Shape{2}, {1, 2}), unused(Shape{3}, {1, 1, 1});
  const real nan = std::numeric_limits<real>::quiet_NaN();
  Tensor gp(Shape{2}, {nan, 7}), gq(Shape{2}, {nan, nan}), gu(Shape{3}, {5, nan, 6});
  Tape tape;
  tape.set_param_grad(pony::ParamGrad::kOverwrite);
  const real seed[2] = {1, 1};
  for (int step = 0; step < 2; ++step) {  // the second step starts from the first's gradients
    tape.clear();
    Var P1 = tape.param(p, gp), P2 = tape.param(p, gp);
    EXPECT_EQ(P1.id, P2.id);
    Var Q = tape.param(q, gq);
    tape.param(unused, gu);
    Var f = P1 * real(5) + P2 * P2 * P2 + Q * P1;  // df/dp = 5 + 3p^2 + q = {33, 19}; df/dq = p
    tape.backward(f, seed);
    EXPECT_EQ(gp[0], real(33));
    EXPECT_EQ(gp[1], real(19));
    EXPECT_EQ(gq[0], real(3));
    EXPECT_EQ(gq[1], real(-2));
    for (int i = 0; i < 3; ++i) EXPECT_EQ(gu[i], real(0));
  }
  Tensor other(Shape{2}, {0, 0});
  EXPECT_THROW(tape.param(other, gp), pony::Error);
  // An explicit kAccumulate binding on the same tape still adds to its buffer.
  tape.clear();
  Tensor ga(Shape{2}, {10, 20});
  tape.backward(tape.param(p, ga, pony::ParamGrad::kAccumulate) * real(2), seed);
  EXPECT_EQ(ga[0], real(12));
  EXPECT_EQ(ga[1], real(22));
}

TEST(Tape, NoGradGuardRecordsNoBackward) {
  ASSERT_TRUE(Tape::grad_enabled());
  Tensor p(Shape{3}, {1, 2, 3}), gp(Shape{3});
  Tensor xin(Shape{3}, {0.5, -1, 2});
  Tape tape;
  Var before = tape.param(p, gp);  // recorded with grad on
  EXPECT_TRUE(before.requires_grad());
  {
    NoGradGuard ng;
    EXPECT_FALSE(Tape::grad_enabled());
    Var P = tape.param(p, gp);
    Var X = tape.input(xin, /*requires_grad=*/true);
    EXPECT_FALSE(P.requires_grad());
    EXPECT_FALSE(X.requires_grad());
    Var y = pony::exp(P * X) + before * before;  // even a grad-requiring leaf gives no gradient here
    EXPECT_FALSE(y.requires_grad());
    for (size_t i = 0; i < tape.size(); ++i) EXPECT_EQ(tape.node(int32_t(i)).backward, nullptr) << i;
    // Values are still computed.
    EXPECT_FLOAT_EQ(y.data()[0], std::exp(0.5f) + 1);
    EXPECT_FLOAT_EQ(y.data()[2], std::exp(6.0f) + 9);
    const real seed[3] = {1, 1, 1};
    tape.backward(y, seed);
    EXPECT_EQ(y.grad(), nullptr);
    EXPECT_EQ(P.grad(), nullptr);
    {
      NoGradGuard inner;
      EXPECT_FALSE(Tape::grad_enabled());
    }
    EXPECT_FALSE(Tape::grad_enabled()) << "inner guard must restore the outer (off) state";
  }
  EXPECT_TRUE(Tape::grad_enabled()) << "guard must restore grad mode";
  for (int i = 0; i < 3; ++i) EXPECT_EQ(gp[i], 0) << "no-grad backward touched the parameter gradient";

  // Recording works again after the guard.
  Var z = before * real(2);
  EXPECT_TRUE(z.requires_grad());
  const real seed[3] = {1, 1, 1};
  tape.backward(z, seed);
  for (int i = 0; i < 3; ++i) EXPECT_EQ(gp[i], 2);
}

TEST(Tape, MillionOpChainRunsWithoutRecursionAndBoundedMemory) {
  constexpr int kIters = 500000;  // two recorded ops each: 10^6 ops
  const real c = real(1.0000001), d = real(1e-3);
  Tensor x0(Shape{16});
  for (int i = 0; i < 16; ++i) x0[i] = real(0.25) * real(i) - 1;
  Tensor seed = Tensor::full(Shape{16}, 1);

  // The same arithmetic in plain float: forward value and the chain rule's product of c.
  std::vector<real> ref(16);
  for (int i = 0; i < 16; ++i) {
    real v = x0[i];
    for (int k = 0; k < kIters; ++k) {
      // volatile keeps the product rounded to float, as the tape's two separate ops do (no FMA).
      volatile real prod = v * c;
      v = prod + d;
    }
    ref[i] = v;
  }
  real ref_grad = 1;
  for (int k = 0; k < kIters; ++k) ref_grad = ref_grad * c;

  Tape tape;
  size_t chunks_first = 0;
  for (int run = 0; run < 2; ++run) {
    tape.clear();
    Var x = tape.input(x0);
    Var v = x;
    for (int k = 0; k < kIters; ++k) v = v * c + d;
    ASSERT_EQ(tape.size(), size_t(2 * kIters + 1));
    tape.backward(v, seed.data());
    ASSERT_NE(x.grad(), nullptr);
    for (int i = 0; i < 16; ++i) {
      EXPECT_NEAR(v.data()[i], ref[i], 1e-6 * std::abs(ref[i]) + 1e-6) << i;
      EXPECT_NEAR(x.grad()[i], ref_grad, 1e-6 * ref_grad) << i;
    }
    // The float product drifts from the exact c^N by rounding only (c - 1 is a few ulps).
    EXPECT_NEAR(double(x.grad()[0]), std::pow(double(c), kIters), 0.01);
    const size_t reserved = tape.arena().bytes_reserved();
    EXPECT_LT(reserved, size_t(600) << 20) << "arena grew to " << reserved << " bytes";
    if (run == 0) chunks_first = tape.arena().chunk_allocations();
    else EXPECT_EQ(tape.arena().chunk_allocations(), chunks_first) << "second run grew the arena";
  }
}

TEST(Tape, ShapeErrorsNameTheOpAndBothShapes) {
  Tape tape;
  Var a = tape.input(Tensor(Shape{2, 3})), b = tape.input(Tensor(Shape{4}));
  const size_t nodes = tape.size();
  std::string msg = error_of([&] { pony::add(a, b); });
  EXPECT_NE(msg.find("add"), std::string::npos) << msg;
  EXPECT_NE(msg.find("[2, 3]"), std::string::npos) << msg;
  EXPECT_NE(msg.find("[4]"), std::string::npos) << msg;
  EXPECT_EQ(tape.size(), nodes) << "a failed op must not leave a node on the tape";

  msg = error_of([&] { pony::mul(b, a); });
  EXPECT_NE(msg.find("mul"), std::string::npos) << msg;
  EXPECT_NE(msg.find("[4]"), std::string::npos) << msg;
  EXPECT_NE(msg.find("[2, 3]"), std::string::npos) << msg;

  Var c = tape.input(Tensor(Shape{3, 1, 5})), d = tape.input(Tensor(Shape{2, 4}));
  msg = error_of([&] { pony::div(c, d); });
  EXPECT_NE(msg.find("div"), std::string::npos) << msg;
  EXPECT_NE(msg.find("[3, 1, 5]"), std::string::npos) << msg;
  EXPECT_NE(msg.find("[2, 4]"), std::string::npos) << msg;

  Tensor p(Shape{3}), g(Shape{4});
  msg = error_of([&] { tape.param(p, g); });
  EXPECT_NE(msg.find("[3]"), std::string::npos) << msg;
  EXPECT_NE(msg.find("[4]"), std::string::npos) << msg;

  EXPECT_THROW(Tensor(Shape{2, 2}, {1, 2, 3}), pony::Error);
  EXPECT_THROW(Shape({1, 2, 3, 4, 5, 6, 7}), pony::Error);
  EXPECT_THROW(a.item(), pony::Error);
  Tape other;
  Var e = other.input(Tensor(Shape{4}));
  EXPECT_THROW(pony::add(b, e), pony::Error);
}

TEST(Tape, BackwardOnNonScalarWithoutSeedThrows) {
  Tape tape;
  Var x = tape.input(Tensor(Shape{2, 2}, {1, 2, 3, 4}));
  Var y = x * x;
  const std::string msg = error_of([&] { tape.backward(y); });
  EXPECT_NE(msg.find("[2, 2]"), std::string::npos) << msg;
  EXPECT_EQ(x.grad(), nullptr) << "a refused backward must not write gradients";
  // A one-element tensor of any rank is fine without a seed.
  Var s = tape.input(Tensor(Shape{1, 1}, {3}));
  Var t = s * s;
  tape.backward(t);
  ASSERT_NE(s.grad(), nullptr);
  EXPECT_EQ(s.grad()[0], 6);
}

TEST(Tape, NoGradientIsAllocatedWhereNoneIsNeeded) {
  Tensor p(Shape{4}, {1, 2, 3, 4}), gp(Shape{4});
  Tape tape;
  Var c1 = tape.constant(Tensor(Shape{4}, {0.5, 1, 1.5, 2}));
  Var c2 = tape.input(Tensor(Shape{4}, {1, 1, 1, 1}), /*requires_grad=*/false);
  Var k = pony::exp(c1) * c2 + real(1);  // built only from constants
  EXPECT_FALSE(k.requires_grad());
  EXPECT_EQ(k.node().backward, nullptr);
  Var P = tape.param(p, gp);
  Var y = P * k;
  EXPECT_TRUE(y.requires_grad());
  const size_t used_before = tape.arena().bytes_used();
  const real seed[4] = {1, 1, 1, 1};
  tape.backward(y, seed);
  EXPECT_EQ(k.grad(), nullptr);
  EXPECT_EQ(c1.grad(), nullptr);
  EXPECT_EQ(c2.grad(), nullptr);
  ASSERT_NE(y.grad(), nullptr);
  // Only y's gradient was allocated on the arena (P's lives in gp): one 64-byte block.
  EXPECT_LE(tape.arena().bytes_used() - used_before, size_t(64));
  for (int i = 0; i < 4; ++i) EXPECT_FLOAT_EQ(gp[i], std::exp(0.5f * (i + 1)) + 1);
  // grad_tensor() of a node without gradient is zeros.
  Tensor z = k.grad_tensor();
  for (int i = 0; i < 4; ++i) EXPECT_EQ(z[i], 0);
}

// A loss reached first writes its prediction's gradient without zeroing it (the arena here holds
// the last pass's junk); reached after another consumer, it adds. Sizes on both sides of the
// gradient's parallel zero fill.
TEST(Tape, LossOverwritesPredictionGradientOnlyWhenFirst) {
  for (const int64_t n : {int64_t(1000), int64_t(300000)}) {
    Tensor x(Shape{n}), target(Shape{n}), junk(Shape{n});
    for (int64_t i = 0; i < n; ++i) {
      x[i] = real(std::sin(0.37 * double(i)));
      target[i] = real(std::cos(0.11 * double(i)));
      junk[i] = real(1e6);
    }
    const real c = real(0.25);
    Tape tape;
    for (int order = 0; order < 3; ++order) {
      for (int pass = 0; pass < 2; ++pass) {  // pass 0 leaves junk in the arena's grad blocks
        tape.clear();
        Var vx = tape.input(pass == 0 ? junk : x);
        Var vt = tape.constant(target);
        // Recorded in separate statements: the operands of + may be evaluated in either order.
        Var first, second;
        if (order == 0) {  // the sum's backward runs first, then the loss adds
          first = mse_loss(vx, vt);
          second = sum(vx * c);
        } else {  // the loss's backward runs first; in order 2 pred is its target (gradient 0)
          first = sum(vx * c);
          second = order == 1 ? mse_loss(vx, vt) : mse_loss(vx, vx);
        }
        tape.backward(first + second);
        if (pass == 0) continue;
        int64_t wrong = 0;
        for (int64_t i = 0; i < n; ++i) {
          const double expect = (order == 2 ? 0.0 : 2.0 * (double(x[i]) - double(target[i])) / double(n)) + c;
          wrong += std::fabs(double(vx.grad()[i]) - expect) > 1e-6;
        }
        EXPECT_EQ(wrong, 0) << "n " << n << ", order " << order;
      }
    }
  }
}

}  // namespace
