// motion_chamfer_test.cpp: sequence MSE and the motion chamfer distance on hand-made keypoint
// sequences whose distances are known in closed form.
#include <gtest/gtest.h>

#include <random>

#include "autodiff/error.h"
#include "core/eval/motion_chamfer.h"

using namespace pony::eval;

namespace {

// T frames of K keypoints at (x0 + 0.5 k + t, y0 - k), a walking line.
KeypointSequence line(int T, int K, double x0, double y0) {
  KeypointSequence s;
  for (int t = 0; t < T; ++t) {
    Eigen::MatrixXd f(K, 2);
    for (int k = 0; k < K; ++k) {
      f(k, 0) = x0 + 0.5 * k + t;
      f(k, 1) = y0 - k;
    }
    s.push_back(f);
  }
  return s;
}

std::vector<KeypointSequence> random_set(int n, std::mt19937& g) {
  std::uniform_real_distribution<double> u(0, 256);
  std::vector<KeypointSequence> out;
  for (int i = 0; i < n; ++i) {
    KeypointSequence s;
    for (int t = 0; t < 5; ++t) {
      Eigen::MatrixXd f(17, 2);
      for (int k = 0; k < 17; ++k) f(k, 0) = u(g), f(k, 1) = u(g);
      s.push_back(f);
    }
    out.push_back(s);
  }
  return out;
}

}  // namespace

TEST(MotionChamfer, SequenceMseIsTheMeanSquaredKeypointDistance) {
  const KeypointSequence a = line(4, 17, 10, 20), b = line(4, 17, 13, 24);  // every point moved by (3, 4)
  EXPECT_DOUBLE_EQ(sequence_mse(a, b), 25.0);
  EXPECT_DOUBLE_EQ(sequence_mse(a, a), 0.0);
  KeypointSequence c = a;
  c[2](5, 0) += 17;  // one point of 4 x 17 off by 17: 289 / 68
  EXPECT_DOUBLE_EQ(sequence_mse(a, c), 289.0 / 68.0);
}

TEST(MotionChamfer, ASetAgainstItselfIsZero) {
  std::mt19937 g(5);
  const auto set = random_set(7, g);
  const ChamferResult r = motion_chamfer(set, set);
  EXPECT_EQ(r.mcd, 0.0);
  EXPECT_EQ(r.generated, 7);
  EXPECT_EQ(r.reference, 7);
  // The same sequences in another order and with duplicates: still zero.
  std::vector<KeypointSequence> shuffled(set.rbegin(), set.rend());
  shuffled.push_back(set[3]);
  EXPECT_EQ(motion_chamfer(shuffled, set).mcd, 0.0);
}

TEST(MotionChamfer, DifferentSetsGiveTheClosedFormAndAreSymmetric) {
  // Generated sequences at x offsets 0 and 10, the reference at 1: distances 1 and 81 px^2.
  const std::vector<KeypointSequence> gen = {line(3, 17, 0, 0), line(3, 17, 10, 0)};
  const std::vector<KeypointSequence> ref = {line(3, 17, 1, 0)};
  const ChamferResult r = motion_chamfer(gen, ref);
  EXPECT_DOUBLE_EQ(r.generated_to_reference, 41.0);  // (1 + 81) / 2
  EXPECT_DOUBLE_EQ(r.reference_to_generated, 1.0);
  EXPECT_DOUBLE_EQ(r.mcd, 21.0);
  const ChamferResult s = motion_chamfer(ref, gen);
  EXPECT_DOUBLE_EQ(s.mcd, r.mcd);
  EXPECT_DOUBLE_EQ(s.generated_to_reference, r.reference_to_generated);

  std::mt19937 g(9);
  const auto a = random_set(4, g), b = random_set(6, g);
  const double ab = motion_chamfer(a, b).mcd, ba = motion_chamfer(b, a).mcd;
  EXPECT_GT(ab, 0);
  EXPECT_DOUBLE_EQ(ab, ba);
}

TEST(MotionChamfer, RejectsSequencesThatCannotBeCompared) {
  const std::vector<KeypointSequence> a = {line(3, 17, 0, 0)};
  EXPECT_THROW(motion_chamfer(a, {line(4, 17, 0, 0)}), pony::Error);  // lengths differ
  EXPECT_THROW(motion_chamfer(a, {line(3, 16, 0, 0)}), pony::Error);  // keypoint counts differ
  EXPECT_THROW(motion_chamfer(a, {}), pony::Error);
  KeypointSequence bad = line(3, 17, 0, 0);
  bad[1](0, 1) = std::nan("");
  EXPECT_THROW(motion_chamfer(a, {bad}), pony::Error);
}
