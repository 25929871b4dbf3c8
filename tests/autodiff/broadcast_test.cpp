// broadcast_test.cpp: broadcasting binary ops and expand at sizes that run on the thread pool,
// against serial loops written here. Values are single roundings, so they must match exactly;
// gradients agree to 1e-6 of their terms' magnitudes, since the compiler may fuse a multiply-add
// in one loop and not in the other. The gradcheck registry checks the same layouts in double precision
// on small shapes.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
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
