// losses_test.cpp: every section-9 term of core/model/losses.h against values worked out by hand
// on tensors of a few pixels (their gradients are checked by `pony gradcheck`, losses/*).
#include <gtest/gtest.h>

#include <cmath>

#include "autodiff/error.h"
#include "autodiff/ops.h"
#include "core/model/losses.h"

namespace pony {
namespace {

config::LossWeights no_weights() {
  config::LossWeights w;
  w.mask = w.mask_dt = w.mask_inv_dt = w.rgb = w.feature = w.logit = w.eikonal = 0;
  w.arti_reg = w.deform_reg = w.artivel_smooth = w.campose_smooth = w.teacher = w.kld = 0;
  return w;
}

// N frames of S x S: GT mask 1 on the block [1, S-2] x [1, S-2], 0 elsewhere, valid everywhere.
FrameBatch block_batch(int B, int T, int S) {
  FrameBatch b;
  b.B = B, b.T = T, b.H = S, b.W = S;
  const int64_t N = b.frames();
  b.mask = Tensor(Shape{N, S, S});
  for (int64_t n = 0; n < N; ++n)
    for (int y = 1; y < S - 1; ++y)
      for (int x = 1; x < S - 1; ++x) b.mask[(n * S + y) * S + x] = 1;
  b.valid = Tensor::full(Shape{N, S, S}, 1);
  b.rgb = Tensor(Shape{N, S, S, 3});
  b.dt = Tensor(Shape{N, S, S, 2});
  return b;
}

TEST(Losses, IntersectionMaskIsErodedByOnePixelAndGatedByValidAndPrediction) {
  // 7x7: GT block [1,5]^2 (5x5). Prediction 0.5 everywhere -> eroded to [2,4]^2 (3x3).
  FrameBatch b = block_batch(1, 1, 7);
  Tensor pred = Tensor::full(Shape{1, 7, 7}, 0.5f);
  Tensor m = intersection_mask(pred, b.valid, binary_mask(b.mask));
  for (int y = 0; y < 7; ++y)
    for (int x = 0; x < 7; ++x)
      EXPECT_EQ(m[y * 7 + x], (y >= 2 && y <= 4 && x >= 2 && x <= 4) ? 1.0f : 0.0f) << y << "," << x;
  // An invalid pixel at (1,1) removes (2,2), the only eroded pixel whose window reaches it.
  b.valid[1 * 7 + 1] = 0;
  m = intersection_mask(pred, b.valid, binary_mask(b.mask));
  float total = 0;
  for (int i = 0; i < 49; ++i) total += m[i];
  EXPECT_EQ(m[2 * 7 + 2], 0.0f);
  EXPECT_EQ(total, 8.0f);
  // A zero prediction at (3,3) removes every pixel whose 3x3 window holds it: all of [2,4]^2.
  pred[3 * 7 + 3] = 0;
  m = intersection_mask(pred, b.valid, binary_mask(b.mask));
  total = 0;
  for (int i = 0; i < 49; ++i) total += m[i];
  EXPECT_EQ(total, 0.0f);
  // GT values of 0.9 are not foreground (> 0.9 is).
  Tensor soft = Tensor::full(Shape{1, 3, 3}, 0.9f);
  Tensor bm = binary_mask(soft);
  for (int i = 0; i < 9; ++i) EXPECT_EQ(bm[i], 0.0f);
}

TEST(Losses, MaskTermIsReweightedPerFrameByFourTimesP) {
  // Two frames of 3x3 (GT block is the centre pixel). Frame 0 predicts 0 everywhere: error 1 at
  // the centre -> L0 = 1/9. Frame 1 predicts 1 everywhere: 8 wrong pixels -> L1 = 8/9.
  FrameBatch b = block_batch(1, 2, 3);
  Tensor pred(Shape{2, 3, 3});
  for (int i = 9; i < 18; ++i) pred[i] = 1;
  Tape tape;
  RenderOutput ro{tape.input(pred), {}, {}};
  LossInputs in;
  in.batch = &b;
  in.render = &ro;
  in.p_selected = Tensor(Shape{2}, {0.25f, 0.5f});
  config::LossWeights w = no_weights();
  w.mask = 10;
  LossResult r = compute_losses(in, w);
  const double expect = (4 * 0.25 * (1.0 / 9) + 4 * 0.5 * (8.0 / 9)) / 2;
  EXPECT_NEAR(r.total.item(), 10 * expect, 1e-5);
  // The logged value is the plain mean over frames, without the re-weighting.
  EXPECT_NEAR(r.value("mask"), (1.0 / 9 + 8.0 / 9) / 2, 1e-6);
  // The logit target uses the values before re-weighting.
  EXPECT_NEAR(r.logit_target[0], 10.0 / 9, 1e-5);
  EXPECT_NEAR(r.logit_target[1], 80.0 / 9, 1e-5);
  // The valid mask gates the prediction: frame 1 with nothing valid predicts 0 -> L1 = 1/9.
  for (int i = 9; i < 18; ++i) b.valid[i] = 0;
  r = compute_losses(in, w);
  EXPECT_NEAR(r.logit_target[1], 10.0 / 9, 1e-5);
}

TEST(Losses, DistanceTermsUseDtOverTheDivisorWithoutTheValidMask) {
  FrameBatch b = block_batch(1, 1, 2);
  b.valid.fill(0);  // the dt terms ignore it
  // dt_in = 1, 2, 3, 4; dt_out = 8 everywhere; prediction 0.25.
  for (int i = 0; i < 4; ++i) b.dt[i * 2] = float(i + 1), b.dt[i * 2 + 1] = 8;
  Tape tape;
  RenderOutput ro{tape.input(Tensor::full(Shape{1, 2, 2}, 0.25f)), {}, {}};
  LossInputs in;
  in.batch = &b;
  in.render = &ro;
  in.p_selected = Tensor(Shape{1}, {0.25f});  // 4p = 1
  config::LossWeights w = no_weights();
  w.mask_dt = 1, w.mask_inv_dt = 100;
  LossOptions o;
  o.dt_divisor = 256;
  LossResult r = compute_losses(in, w, o);
  EXPECT_NEAR(r.value("mask_dt"), 0.25 * 8 / 256, 1e-7);
  EXPECT_NEAR(r.value("mask_inv_dt"), 0.75 * (1 + 2 + 3 + 4) / 4.0 / 256, 1e-7);
  // Default divisor: the image width (2 here).
  r = compute_losses(in, w);
  EXPECT_NEAR(r.value("mask_dt"), 0.25 * 8 / 2, 1e-6);
}

TEST(Losses, RgbAndFeatureAreAveragedOverChannelsAndPixelsInsideTheIntersection) {
  // 5x5 frame: GT block [1,3]^2 -> eroded M~ = the centre pixel only.
  FrameBatch b = block_batch(1, 1, 5);
  b.feat = Tensor(Shape{1, 5, 5, 16});
  Tensor rgb_pred = Tensor::full(Shape{1, 5, 5, 3}, 0.5f);  // target 0: error 0.5 everywhere
  Tensor feat_pred = Tensor::full(Shape{1, 5, 5, 16}, 0.1f);
  rgb_pred[(2 * 5 + 2) * 3 + 1] = 0.8f;                    // the centre's green differs
  Tape tape;
  RenderOutput ro{tape.input(Tensor::full(Shape{1, 5, 5}, 0.5f)), tape.input(rgb_pred), tape.input(feat_pred)};
  LossInputs in;
  in.batch = &b;
  in.render = &ro;
  in.p_selected = Tensor(Shape{1}, {0.25f});
  config::LossWeights w = no_weights();
  w.rgb = 1, w.feature = 10, w.feature_in_logit = 50;
  LossResult r = compute_losses(in, w);
  EXPECT_NEAR(r.value("rgb"), (0.5 + 0.8 + 0.5) / 75.0, 1e-6);
  EXPECT_NEAR(r.value("feature"), 16 * 0.01 / 400.0, 1e-8);
  EXPECT_NEAR(r.logit_target[0], 1 * (1.8 / 75.0) + 10 * 50 * (0.16 / 400.0), 1e-6);
  // Without feature targets the feature term is skipped.
  b.feat = Tensor();
  r = compute_losses(in, w);
  EXPECT_FALSE(r.has("feature"));
  EXPECT_TRUE(r.has("rgb"));
}

TEST(Losses, LogitLossRegressesTheSelectedLogitOnTheDetachedTarget) {
  FrameBatch b = block_batch(1, 2, 3);
  Tape tape;
  RenderOutput ro{tape.input(Tensor(Shape{2, 3, 3})), {}, {}};  // predicts 0: L = 1/9 per frame
  Var logit = tape.input(Tensor(Shape{2}, {0.0f, 2.0f}));
  LossInputs in;
  in.batch = &b;
  in.render = &ro;
  in.p_selected = Tensor(Shape{2}, {1.0f, 1.0f});
  in.selected_logit = logit;
  config::LossWeights w = no_weights();
  w.mask = 9, w.logit = 1;  // target = 9 * 1/9 = 1 per frame
  LossResult r = compute_losses(in, w);
  EXPECT_NEAR(r.value("logit"), ((0 - 1) * (0 - 1) + (2 - 1) * (2 - 1)) / 2.0, 1e-6);
  tape.backward(r.total);
  // d/dlogit of mean (l - 1)^2 = (l - 1): the target passes no gradient back to the mask.
  EXPECT_NEAR(logit.grad()[0], -1, 1e-6);
  EXPECT_NEAR(logit.grad()[1], 1, 1e-6);
}

TEST(Losses, SecondOrderSmoothnessStaysInsideEachSequence) {
  // B = 2, T = 4, one angle: sequence 0 is t^2 (acceleration 2), sequence 1 is constant 100. A
  // difference taken across the sequence boundary would see a jump of ~91.
  Tensor a(Shape{8, 1, 1}, {0, 1, 4, 9, 100, 100, 100, 100});
  Tape tape;
  FrameBatch b;
  b.B = 2, b.T = 4;
  LossInputs in;
  in.batch = &b;
  in.angles = tape.input(a);
  config::LossWeights w = no_weights();
  w.artivel_smooth = 1, w.arti_reg = 0.1;
  LossResult r = compute_losses(in, w);
  EXPECT_NEAR(r.value("artivel_smooth"), (4 + 4 + 0 + 0) / 4.0, 1e-5);
  EXPECT_NEAR(r.value("arti_reg"), (0 + 1 + 16 + 81 + 4 * 10000) / 8.0, 1e-2);
  // arti_reg waits for its gate; T < 3 has no acceleration.
  LossOptions o;
  o.arti_reg_on = false;
  b.B = 4, b.T = 2;
  in.deformation = in.angles;
  w.deform_reg = 1;
  r = compute_losses(in, w, o);
  EXPECT_TRUE(r.has("deform_reg"));
  EXPECT_FALSE(r.has("arti_reg"));
  EXPECT_FALSE(r.has("artivel_smooth"));
  EXPECT_THROW(compute_losses(in, no_weights()), Error);  // nothing at all computed
}

TEST(Losses, CameraPoseSmoothnessIsFirstOrderPerSequence) {
  // B = 2, T = 2 of a 6-d pose: sequence 0 moves by 1 in one coordinate, sequence 1 by 2 in all.
  Tensor p(Shape{4, 6});
  p[6 + 0] = 1;
  for (int k = 0; k < 6; ++k) p[18 + k] = 2, p[12 + k] = 50;  // frame 2 = seq 1, t 0 at 50, t 1 at 2
  Tape tape;
  FrameBatch b;
  b.B = 2, b.T = 2;
  LossInputs in;
  in.batch = &b;
  in.pose6 = tape.input(p);
  config::LossWeights w = no_weights();
  w.campose_smooth = 1;
  EXPECT_NEAR(compute_losses(in, w).value("campose_smooth"), (1.0 + 6 * 48.0 * 48.0) / 12.0, 1e-3);
}

TEST(Losses, DeformationTeacherAndKl) {
  Tape tape;
  LossInputs in;
  in.deformation = tape.input(Tensor(Shape{1, 2, 3}, {0.1f, 0, 0, 0, 0.2f, 0}));
  in.vae_angles = tape.input(Tensor(Shape{1, 1, 2, 3}, {1, 2, 3, 4, 5, 6}));
  in.teacher_angles = Tensor(Shape{1, 1, 2, 3}, {1, 2, 3, 4, 5, 4});
  in.mu = tape.input(Tensor(Shape{2, 2}, {1, 0, 0, 0}));
  in.logvar = tape.input(Tensor(Shape{2, 2}, {0, 0, 0, std::log(2.0f)}));
  config::LossWeights w = no_weights();
  w.deform_reg = 10, w.teacher = 100, w.kld = 0.001;
  LossResult r = compute_losses(in, w);
  EXPECT_NEAR(r.value("deform_reg"), (0.01 + 0.04) / 6, 1e-7);
  EXPECT_NEAR(r.value("teacher"), 4.0 / 6, 1e-6);
  // Row 0: -0.5 (1 + 0 - 1 - 1) = 0.5; row 1: -0.5 (1 + ln2 - 0 - 2) = 0.5 (1 - ln2).
  EXPECT_NEAR(r.value("kld"), (0.5 + 0.5 * (1 - std::log(2.0))) / 2, 1e-6);
  EXPECT_NEAR(r.total.item(), 10 * r.value("deform_reg") + 100 * r.value("teacher") + 0.001 * r.value("kld"), 1e-5);
  EXPECT_TRUE(r.logit_target.numel() == 0);  // no render, no target
}

TEST(Losses, ZeroWeightsSkipTermsAndBadShapesAreNamed) {
  FrameBatch b = block_batch(1, 1, 3);
  Tape tape;
  RenderOutput ro{tape.input(Tensor(Shape{1, 3, 3})), tape.input(Tensor(Shape{1, 3, 3, 3})), {}};
  LossInputs in;
  in.batch = &b;
  in.render = &ro;
  in.p_selected = Tensor(Shape{1}, {1.0f});
  config::LossWeights w = no_weights();
  w.mask = 1;
  LossResult r = compute_losses(in, w);
  ASSERT_EQ(r.terms.size(), 1u);
  EXPECT_EQ(r.terms[0].first, "mask");
  in.p_selected = Tensor(Shape{2});
  try {
    compute_losses(in, w);
    FAIL() << "expected an error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("p_selected"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace pony
