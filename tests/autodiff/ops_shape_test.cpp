// ops_shape_test.cpp: forward values of shape ops that no layer's PyTorch fixture pins down
// (the gradcheck registry checks their backward against finite differences, not their values).
// flip: torch.flip(x, dims=[axis]) written out by hand on small shapes.
#include <gtest/gtest.h>

#include <vector>

#include "autodiff/error.h"
#include "autodiff/ops_shape.h"
#include "autodiff/tape.h"
#include "autodiff/tensor.h"

namespace {

using namespace pony;

std::vector<real> values(Var v) { return std::vector<real>(v.data(), v.data() + v.numel()); }

TEST(Flip, ReversesOneAxisAndLeavesTheOthers) {
  Tape tape;
  // x [2,3,2] = 0..11.
  std::vector<real> x(12);
  for (int i = 0; i < 12; ++i) x[size_t(i)] = real(i);
  Var X = tape.constant(Shape{2, 3, 2}, x.data());
  EXPECT_EQ(values(flip(X, 0)), (std::vector<real>{6, 7, 8, 9, 10, 11, 0, 1, 2, 3, 4, 5}));
  EXPECT_EQ(values(flip(X, 1)), (std::vector<real>{4, 5, 2, 3, 0, 1, 10, 11, 8, 9, 6, 7}));
  EXPECT_EQ(values(flip(X, -1)), (std::vector<real>{1, 0, 3, 2, 5, 4, 7, 6, 9, 8, 11, 10}));
  EXPECT_EQ(flip(X, 1).shape(), (Shape{2, 3, 2}));
  EXPECT_EQ(values(flip(flip(X, 1), 1)), x);
  EXPECT_THROW(flip(X, 3), pony::Error);
  EXPECT_THROW(flip(X, -4), pony::Error);
}

TEST(Flip, GradientIsTheFlippedSeed) {
  Tensor p(Shape{1, 3}, {1, 2, 3}), gp(Shape{1, 3});
  Tape tape;
  Var y = flip(tape.param(p, gp), 1);
  const real seed[3] = {10, 20, 30};
  tape.backward(y, seed);
  EXPECT_EQ(gp[0], real(30));
  EXPECT_EQ(gp[1], real(20));
  EXPECT_EQ(gp[2], real(10));
}

}  // namespace
