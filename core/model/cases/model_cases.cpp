// model_cases.cpp: finite-difference checks of the model parts. The viewpoint's argmax selection is
// discrete, so its inputs keep the selected logit well below the others: a step of 1e-4 never
// changes the choice.
#include "core/model/cases/model_cases.h"

#include "autodiff/cases/cases.h"
#include "autodiff/ops.h"
#include "core/model/viewpoint.h"

PONY_NS_BEGIN

namespace {

void add_viewpoint_cases(GradcheckRegistry& r) {
  for (int64_t iter : {int64_t(0), int64_t(500000)}) {
    const std::string name = "viewpoint/quadlookat/iter" + std::to_string(iter);
    Tensor raw = case_randn(name, 0, Shape{3, 19});
    for (int n = 0; n < 3; ++n) raw[n * 19 + 4 * n] -= 3;  // frame n selects hypothesis n
    r.push_back({name, {raw}, {}, [iter](Tape&, std::span<const Var> in) {
                   ViewpointOptions o;
                   const Viewpoint v = predict_viewpoint(in[0], iter, o);
                   return concat({reshape(v.w2c, {3, 16}), v.pose6, reshape(v.selected_logit, {3, 1})}, 1);
                 }});
  }
  {
    const std::string name = "viewpoint/mirror_pose_raw";
    r.push_back({name, {case_randn(name, 0, Shape{2, 19})}, {},
                 [](Tape&, std::span<const Var> in) { return mirror_pose_raw(in[0]); }});
  }
  {
    const std::string name = "viewpoint/hypothesis_loss";
    Tensor raw = case_randn(name, 0, Shape{2, 19});
    raw[0] -= 3;
    Tensor target = case_randn(name, 1, Shape{2});
    r.push_back({name, {raw}, {}, [target](Tape&, std::span<const Var> in) {
                   return hypothesis_loss(predict_viewpoint(in[0], 100000, ViewpointOptions{}), target);
                 }});
  }
}

}  // namespace

// Each part's case file defines its add_*_cases (declared in model_cases.h) and adds one line here.
void register_model_cases(GradcheckRegistry& r) {
  add_viewpoint_cases(r);
  add_shape_cases(r);
  add_loss_cases(r);
  add_image_cases(r);
  add_vae_cases(r);
}

PONY_NS_END
