// test_downsample.cpp: the MSAA resampling ops: nearest downsample takes the top-left sub-sample,
// nearest upsample replicates, the average pool means each block, ranks 3 and 4, bad sizes, and
// their backward in float (the double gradient checks are in render/cases/antialias_cases.cpp).
#include <gtest/gtest.h>

#include "autodiff/error.h"
#include "autodiff/ops_reduce.h"
#include "render/downsample.h"

namespace pony {
namespace {

Tensor ramp(const Shape& s) {
  Tensor t(s);
  for (int64_t i = 0; i < t.numel(); ++i) t[i] = real(i % 97) * real(0.25) - real(3);
  return t;
}

TEST(Resample, DownsampleTakesTopLeftSubSample) {
  const int N = 2, H = 3, W = 4, C = 2, s = 3;
  Tape t;
  const Tensor x = ramp(Shape{N, H * s, W * s, C});
  Var d = downsample_nearest(t.constant(x), s);
  ASSERT_EQ(d.shape(), (Shape{N, H, W, C}));
  for (int n = 0; n < N; ++n)
    for (int y = 0; y < H; ++y)
      for (int xx = 0; xx < W; ++xx)
        for (int c = 0; c < C; ++c)
          EXPECT_EQ(d.data()[((n * H + y) * W + xx) * C + c], x[((int64_t(n) * H * s + y * s) * W * s + xx * s) * C + c]);
}

TEST(Resample, UpsampleReplicatesAndPoolMeans) {
  const int N = 1, H = 2, W = 3, s = 2;
  Tape t;
  const Tensor x = ramp(Shape{N, H, W});  // rank 3: one channel
  Var u = upsample_nearest(t.constant(x), s);
  ASSERT_EQ(u.shape(), (Shape{N, H * s, W * s}));
  for (int y = 0; y < H * s; ++y)
    for (int xx = 0; xx < W * s; ++xx) EXPECT_EQ(u.data()[y * W * s + xx], x[(y / s) * W + xx / s]);
  Var p = avg_pool(u, s);  // the mean of a replicated block is the value
  for (int64_t i = 0; i < x.numel(); ++i) EXPECT_FLOAT_EQ(p.data()[i], x[i]);
  const Tensor f = ramp(Shape{1, 4, 4, 1});
  Var q = avg_pool(t.constant(f), 2);
  EXPECT_FLOAT_EQ(q.data()[0], (f[0] + f[1] + f[4] + f[5]) / 4);
  EXPECT_FLOAT_EQ(q.data()[3], (f[10] + f[11] + f[14] + f[15]) / 4);
}

TEST(Resample, BackwardScattersSumsAndSpreads) {
  Tape t;
  Tensor x = ramp(Shape{1, 4, 4, 1}), gx(x.shape());
  gx.fill(0);
  Var v = t.param(x, gx);
  t.backward(sum(downsample_nearest(v, 2)));
  for (int y = 0; y < 4; ++y)
    for (int xx = 0; xx < 4; ++xx) EXPECT_EQ(gx[y * 4 + xx], (y % 2 == 0 && xx % 2 == 0) ? 1 : 0);
  Tape t2;
  gx.fill(0);
  Var v2 = t2.param(x, gx);
  t2.backward(sum(avg_pool(v2, 2)));
  for (int64_t i = 0; i < 16; ++i) EXPECT_FLOAT_EQ(gx[i], 0.25f);
  Tape t3;
  Tensor c = ramp(Shape{1, 2, 2, 1}), gc(c.shape());
  gc.fill(0);
  Var v3 = t3.param(c, gc);
  t3.backward(sum(upsample_nearest(v3, 3)));
  for (int64_t i = 0; i < 4; ++i) EXPECT_EQ(gc[i], 9);
}

TEST(Resample, BadSizesThrow) {
  Tape t;
  Var x = t.constant(ramp(Shape{1, 5, 4, 2}));
  EXPECT_THROW(downsample_nearest(x, 2), Error);  // 5 rows not divisible
  EXPECT_THROW(avg_pool(x, 0), Error);
  EXPECT_THROW(upsample_nearest(t.constant(ramp(Shape{4, 2})), 2), Error);
}

}  // namespace
}  // namespace pony
