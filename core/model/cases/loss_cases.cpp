// loss_cases.cpp: finite-difference checks of every section-9 term through compute_losses, one
// case per term (all other weights 0) and one with every term at once. A tiny batch (B = 2
// sequences x T = 3 frames of 5 x 5 pixels) keeps each case small. Predicted masks lie in
// (0.05, 0.95), so binarise(M_hat * V > 0) and hence M~ never change under a step; the rgb
// prediction is drawn away from the L1 kink. The logit case differentiates the logit only: its
// target is detached by definition, so perturbing the mask would move it without a gradient.
#include <string>

#include "autodiff/cases/cases.h"
#include "autodiff/ops.h"
#include "core/model/cases/model_cases.h"
#include "core/model/losses.h"

PONY_NS_BEGIN

namespace {

constexpr int kB = 2, kT = 3, kS = 5, kJ = 4, kV = 6;
constexpr int64_t kN = kB * kT;

FrameBatch case_batch(const std::string& name) {
  FrameBatch b;
  b.B = kB, b.T = kT, b.H = kS, b.W = kS;
  b.rgb = case_uniform(name, 100, Shape{kN, kS, kS, 3}, 0, 1);
  b.mask = case_uniform(name, 101, Shape{kN, kS, kS}, 0, 1);
  // A solid block in every frame so that the eroded intersection is not empty.
  for (int64_t n = 0; n < kN; ++n)
    for (int y = 1; y < 4; ++y)
      for (int x = 1; x < 4; ++x) b.mask[(n * kS + y) * kS + x] = 1;
  b.dt = case_uniform(name, 102, Shape{kN, kS, kS, 2}, 0, 4);
  b.valid = Tensor::full(Shape{kN, kS, kS}, 1);
  for (int64_t n = 0; n < kN; ++n) b.valid[n * kS * kS] = 0;  // one invalid corner per frame
  b.feat = case_uniform(name, 103, Shape{kN, kS, kS, 16}, 0, 1);
  return b;
}

config::LossWeights only(const std::string& term) {
  config::LossWeights w;
  w.mask = w.mask_dt = w.mask_inv_dt = w.rgb = w.feature = w.logit = w.eikonal = 0;
  w.arti_reg = w.deform_reg = w.artivel_smooth = w.campose_smooth = w.teacher = w.kld = 0;
  w.feature_in_logit = 50;
  if (term == "mask") w.mask = 10;
  if (term == "mask_dt") w.mask_dt = 2;
  if (term == "mask_inv_dt") w.mask_inv_dt = 100;
  if (term == "rgb") w.rgb = 1;
  if (term == "feature") w.feature = 10;
  if (term == "logit") w.logit = 1, w.mask = 10, w.mask_inv_dt = 100, w.rgb = 1, w.feature = 10;
  if (term == "eikonal") w.eikonal = 0.01;
  if (term == "arti_reg") w.arti_reg = 0.1;
  if (term == "deform_reg") w.deform_reg = 10;
  if (term == "artivel_smooth") w.artivel_smooth = 1;
  if (term == "campose_smooth") w.campose_smooth = 1;
  if (term == "teacher") w.teacher = 100;
  if (term == "kld") w.kld = 0.001;
  return w;
}

// Inputs, in this order, for every case.
enum Input { kMask, kRgb, kFeat, kLogit, kAngles, kDeform, kPose6, kEikonal, kVae, kMu, kLogvar, kCount };

std::vector<Tensor> case_inputs(const std::string& name, const FrameBatch& b) {
  std::vector<Tensor> in(kCount);
  in[kMask] = case_uniform(name, 0, Shape{kN, kS, kS}, 0.05, 0.95);
  Tensor d = case_uniform(name, 1, Shape{kN, kS, kS, 3}, -0.5, 0.5);
  nudge_from(d, {0}, 0.05);
  in[kRgb] = Tensor(d.shape());
  for (int64_t i = 0; i < d.numel(); ++i) in[kRgb][i] = b.rgb[i] + d[i];
  in[kFeat] = case_uniform(name, 2, Shape{kN, kS, kS, 16}, 0, 1);
  in[kLogit] = case_randn(name, 3, Shape{kN});
  in[kAngles] = case_randn(name, 4, Shape{kN, kJ, 3}, 0.5);
  in[kDeform] = case_randn(name, 5, Shape{kN, kV, 3}, 0.1);
  in[kPose6] = case_randn(name, 6, Shape{kN, 6});
  in[kEikonal] = case_uniform(name, 7, Shape{}, 0.5, 1.5);
  in[kVae] = case_randn(name, 8, Shape{kB, kT, kJ, 3});
  in[kMu] = case_randn(name, 9, Shape{kB, 8});
  in[kLogvar] = case_randn(name, 10, Shape{kB, 8}, 0.5);
  return in;
}

void add_case(GradcheckRegistry& r, const std::string& term, config::LossWeights w, std::vector<bool> diff = {}) {
  const std::string name = "losses/" + term;
  FrameBatch batch = case_batch(name);
  Tensor p = case_uniform(name, 200, Shape{kN}, 0.25, 1);
  Tensor teacher = case_randn(name, 201, Shape{kB, kT, kJ, 3});
  r.push_back({name, case_inputs(name, batch), std::move(diff),
               [batch, p, teacher, w](Tape&, std::span<const Var> in) {
                 RenderOutput ro{in[kMask], in[kRgb], in[kFeat]};
                 LossInputs li;
                 li.batch = &batch;
                 li.render = &ro;
                 li.p_selected = p;
                 li.selected_logit = in[kLogit];
                 li.angles = in[kAngles];
                 li.deformation = in[kDeform];
                 li.pose6 = in[kPose6];
                 li.eikonal = square(in[kEikonal]);
                 li.vae_angles = in[kVae];
                 li.teacher_angles = teacher;
                 li.mu = in[kMu];
                 li.logvar = in[kLogvar];
                 return compute_losses(li, w).total;
               }});
}

}  // namespace

void add_loss_cases(GradcheckRegistry& r) {
  for (const char* term : {"mask", "mask_dt", "mask_inv_dt", "rgb", "feature", "eikonal", "arti_reg", "deform_reg",
                           "artivel_smooth", "campose_smooth", "teacher", "kld"})
    add_case(r, term, only(term));
  std::vector<bool> logit_only(kCount, false);
  logit_only[kLogit] = true;
  add_case(r, "logit", only("logit"), logit_only);
  config::LossWeights all;  // the reference's weights with a non-zero mask_dt; no logit (see above)
  all.mask_dt = 2;
  all.logit = 0;
  add_case(r, "all", all);
}

PONY_NS_END
