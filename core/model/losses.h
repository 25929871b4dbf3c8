// losses.h: every loss and regulariser of REFERENCE.md section 9 (and the stage-2 terms of section
// 7), weighted by config::LossWeights, as tape ops.
//
// Shapes follow model_types.h: N = B*T frames, frame t of sequence b is n = b*T + t; images
// [N,H,W,C] channel-last. Reconstruction terms are first computed per frame ([N]), then each is
// multiplied per frame by 4 * p_selected (the viewpoint's detached probability of the selected
// hypothesis) and averaged over frames. Their per-frame values BEFORE that re-weighting, weighted
// and summed (the feature term's weight times feature_in_logit), give the detached target the
// selected hypothesis' logit regresses (L_hyp, section 5). A weight of 0 skips a term entirely.
// Only config::LossWeights (a plain struct) is used from the config library, so nothing links it.
#pragma once
#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include "autodiff/tape.h"
#include "core/config/run_config.h"
#include "core/model/model_types.h"

PONY_NS_BEGIN

struct LossOptions {
  // dt maps are in pixels; the losses divide them by this. 0 = the image width, which is the
  // reference's in_image_size (256 at 256 px) and keeps the term's scale when a preset renders
  // smaller images.
  double dt_divisor = 0;
  bool arti_reg_on = true;  // the caller's iteration gate (schedule.arti_reg_iter)
};

// Everything the losses read. Empty Vars / Tensors switch their terms off (whatever the weight):
// no render -> no reconstruction terms and no logit loss (stage 2); no angles -> no articulation
// terms; and so on.
struct LossInputs {
  const FrameBatch* batch = nullptr;    // required for the reconstruction and temporal terms (B, T)
  const RenderOutput* render = nullptr;
  Tensor p_selected;                    // [N] detached probability of the selected hypothesis
  Var selected_logit;                   // [N] logit of the selected hypothesis (L_hyp)
  Var angles;                           // [N,J,3] constrained bone angles (arti_reg, artivel_smooth)
  Var deformation;                      // [N,V,3] dV, already times 0.1 (deform_reg)
  Var pose6;                            // [N,6] selected forward + translation (campose_smooth)
  Var eikonal;                          // scalar, computed by the shape side (sdf_gradient_reg)
  Var vae_angles;                       // [B,T,J,3] constrained VAE angles (stage 2 teacher)
  Tensor teacher_angles;                // same shape, frozen stage-1 network (no gradient)
  Var mu, logvar;                       // [B,D] VAE posterior (KL)
};

struct LossResult {
  Var total;                                          // scalar: sum of weight * term
  // Unweighted value of every computed term, in order; the reconstruction terms are logged as their
  // plain mean over frames (without the 4 p re-weighting that enters `total`).
  std::vector<std::pair<std::string, double>> terms;
  Tensor logit_target;                                // [N] detached (empty without a render)
  double value(const std::string& name) const;        // a term's value; throws when it was not computed
  bool has(const std::string& name) const;
};

// The full objective. Throws pony::Error naming the input whose shape does not match.
LossResult compute_losses(const LossInputs& in, const config::LossWeights& w, const LossOptions& o = {});

// The pieces, exposed for tests and for other objectives.
// The binary ground-truth mask: mask > 0.9, [N,H,W].
Tensor binary_mask(const Tensor& mask);
// M~ = erode(binarise(M_hat * V > 0) AND M), erosion = 3x3 average pool (zero padding, divisor 9,
// as PyTorch's avg_pool2d with count_include_pad) > 0.99; [N,H,W], detached.
Tensor intersection_mask(const Tensor& mask_pred, const Tensor& valid, const Tensor& gt_binary);
// Per-frame [N] terms.
Var mask_l2_per_frame(Var mask_pred, const Tensor& valid, const Tensor& gt_binary);
Var mask_dt_per_frame(Var mask_pred, const Tensor& dt, double divisor);      // mean M_hat * dt_out / d
Var mask_inv_dt_per_frame(Var mask_pred, const Tensor& dt, double divisor);  // mean (1 - M_hat) * dt_in / d
Var masked_l1_per_frame(Var pred, const Tensor& target, const Tensor& m);    // mean over C*H*W of m |pred - target|
Var masked_mse_per_frame(Var pred, const Tensor& target, const Tensor& m);   // mean over C*H*W of m (pred - target)^2
// mean over frames of 4 * p_n * per_frame_n.
Var reweight_by_probability(Var per_frame, const Tensor& p_selected);
// Regularisers.
Var mean_square(Var x);                           // arti_reg, deform_reg, the teacher MSE is mean_square(a - b)
Var second_order_smooth(Var x, int B, int T);     // x [B*T, ...]: mean of (x_{t+2} - 2 x_{t+1} + x_t)^2
Var first_order_smooth(Var x, int B, int T);      // x [B*T, ...]: mean of (x_{t+1} - x_t)^2
Var kl_divergence(Var mu, Var logvar);            // mean over rows of -0.5 sum(1 + lv - mu^2 - exp(lv))

PONY_NS_END
