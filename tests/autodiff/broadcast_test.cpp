// broadcast_test.cpp: broadcasting binary ops and expand at sizes that run on the thread pool,
// against serial loops written here. Values are single roundings, so they must match exactly;
// gradients agree to 1e-6 of their terms' magnitudes, since the compiler may fuse a multiply-add
// in one loop and not in the other. The gradcheck registry checks the same layouts in double precision
// on small shapes.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <vector>

#include "autodiff/broadcast.h"
#include "autodiff/ops_elementwise.h"
#include "autodiff/ops_shape.h"
#include "autodiff/tape.h"
#include "autodiff/tensor.h"

namespace {

using namespace pony;

// Relative to `scale`, the sum of the terms' magnitudes (a sum that cancels keeps their rounding).
bool close(real got, real want, real scale) { return std::fabs(got - want) <= 1e-6 * std::max<real>(scale, 1e-3); }

Tensor wave(const Shape& s, double f, double offset = 0) {
  Tensor t(s);
  for (int64_t i = 0; i < t.numel(); ++i) t[i] = real(std::sin(f * double(i)) + offset);
  return t;
}

TEST(Broadcast, PrefixLayoutsArePlannedAsPrefixes) {
  EXPECT_EQ(BroadcastPlan(Shape{7, 3}, Shape{7, 1}, "t").kind, BroadcastPlan::kPrefixB);
  EXPECT_EQ(BroadcastPlan(Shape{2, 1, 1}, Shape{2, 3, 4}, "t").kind, BroadcastPlan::kPrefixA);
  EXPECT_EQ(BroadcastPlan(Shape{2, 1, 1}, Shape{2, 3, 4}, "t").inner, 12);
  EXPECT_EQ(BroadcastPlan(Shape{1, 3, 1}, Shape{2, 3, 4}, "t").kind, BroadcastPlan::kGeneral);
  EXPECT_EQ(BroadcastPlan(Shape{2, 3, 4}, Shape{3, 1}, "t").kind, BroadcastPlan::kGeneral);
}

// [P, C] * [P, 1] and [P, 1] / [P, C]: values and both gradients, P large enough for the pool.
TEST(Broadcast, PerRowOperandMatchesSerialLoops) {
  const int64_t P = 150000, C = 3;
  const Tensor a = wave(Shape{P, C}, 0.37, 1.5), b = wave(Shape{P, 1}, 0.11, -0.5), seed = wave(Shape{P, C}, 0.05);
  for (const bool div : {false, true}) {
    Tape t;
    Var va = t.input(a), vb = t.input(b);
    Var y = div ? vb / va : va * vb;
    t.backward(y, seed.data());
    std::vector<real> ga(size_t(P * C), 0), gb(size_t(P), 0), gb_scale(size_t(P), 0);
    int64_t wrong = 0;
    for (int64_t r = 0; r < P; ++r)
      for (int64_t c = 0; c < C; ++c) {
        const int64_t i = r * C + c;
        const real g = seed[i];
        if (div) {
          wrong += y.data()[i] != b[r] / a[i];
          gb[size_t(r)] += g / a[i];
          gb_scale[size_t(r)] += std::fabs(g / a[i]);
          ga[size_t(i)] += -g * b[r] / (a[i] * a[i]);
        } else {
          wrong += y.data()[i] != a[i] * b[r];
          ga[size_t(i)] += g * b[r];
          gb[size_t(r)] += g * a[i];
          gb_scale[size_t(r)] += std::fabs(g * a[i]);
        }
      }
    for (int64_t i = 0; i < P * C; ++i) wrong += !close(va.grad()[i], ga[size_t(i)], std::fabs(ga[size_t(i)]));
    for (int64_t r = 0; r < P; ++r) wrong += !close(vb.grad()[r], gb[size_t(r)], gb_scale[size_t(r)]);
    EXPECT_EQ(wrong, 0) << (div ? "div" : "mul");
  }
}

// [V, 3, C] * [V, 1, C] (the eikonal term's tangents times a ReLU's slope) and a product where
// both operands stretch, neither along dim 0: the summed operands run in blocks along dim 0.
TEST(Broadcast, OperandsUnstretchedAlongDimZeroMatchSerialLoops) {
  const int64_t V = 3000, K = 3, C = 16;
  const Tensor a = wave(Shape{V, K, C}, 0.37), b = wave(Shape{V, 1, C}, 0.11), seed = wave(Shape{V, K, C}, 0.05);
  const Tensor c = wave(Shape{V, 1, C}, 0.23), d = wave(Shape{V, K, 1}, 0.19);
  Tape t;
  Var va = t.input(a), vb = t.input(b), vc = t.input(c), vd = t.input(d);
  Var y = va * vb + vc * vd;
  t.backward(y, seed.data());
  std::vector<real> gb(size_t(V * C), 0), sb(size_t(V * C), 0), gc(size_t(V * C), 0), sc(size_t(V * C), 0),
      gd(size_t(V * K), 0), sd(size_t(V * K), 0);
  int64_t wrong = 0;
  for (int64_t v = 0; v < V; ++v)
    for (int64_t k = 0; k < K; ++k)
      for (int64_t j = 0; j < C; ++j) {
        const int64_t i = (v * K + k) * C + j, ib = v * C + j, id = v * K + k;
        const real g = seed[i];
        wrong += !close(y.data()[i], a[i] * b[ib] + c[ib] * d[id], std::fabs(a[i] * b[ib]) + std::fabs(c[ib] * d[id]));
        wrong += !close(va.grad()[i], g * b[ib], std::fabs(g * b[ib]));
        gb[size_t(ib)] += g * a[i];
        sb[size_t(ib)] += std::fabs(g * a[i]);
        gc[size_t(ib)] += g * d[id];
        sc[size_t(ib)] += std::fabs(g * d[id]);
        gd[size_t(id)] += g * c[ib];
        sd[size_t(id)] += std::fabs(g * c[ib]);
      }
  for (int64_t i = 0; i < V * C; ++i) {
    wrong += !close(vb.grad()[i], gb[size_t(i)], sb[size_t(i)]);
    wrong += !close(vc.grad()[i], gc[size_t(i)], sc[size_t(i)]);
  }
  for (int64_t i = 0; i < V * K; ++i) wrong += !close(vd.grad()[i], gd[size_t(i)], sd[size_t(i)]);
  EXPECT_EQ(wrong, 0);
  // Twice on the same tape's inputs: the same bits.
  Tape t2;
  Var wa = t2.input(a), wb = t2.input(b), wc = t2.input(c), wd = t2.input(d);
  t2.backward(wa * wb + wc * wd, seed.data());
  EXPECT_EQ(std::memcmp(wb.grad(), vb.grad(), sizeof(real) * size_t(V * C)), 0);
  EXPECT_EQ(std::memcmp(wd.grad(), vd.grad(), sizeof(real) * size_t(V * K)), 0);
}

TEST(Broadcast, ExpandOfTrailingOnesSumsEachRunInOrder) {
  const int64_t P = 70000, C = 5;
  const Tensor x = wave(Shape{P, 1}, 0.2), seed = wave(Shape{P, C}, 0.03);
  Tape t;
  Var vx = t.input(x);
  Var y = expand(vx, Shape{P, C});
  t.backward(y, seed.data());
  int64_t wrong = 0;
  for (int64_t r = 0; r < P; ++r) {
    real s = 0, scale = 0;
    for (int64_t c = 0; c < C; ++c) {
      s += seed[r * C + c];
      scale += std::fabs(seed[r * C + c]);
      wrong += y.data()[r * C + c] != x[r];
    }
    wrong += !close(vx.grad()[r], s, scale);
  }
  EXPECT_EQ(wrong, 0);
}

}  // namespace
