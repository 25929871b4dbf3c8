// viewpoint.cpp: the quadlookat rigid pose (see viewpoint.h), composed of autodiff ops; only the
// argmax selection and the probabilities are computed outside the tape (they carry no gradient).
#include "core/model/viewpoint.h"

#include <algorithm>
#include <cmath>

#include "autodiff/ops.h"
#include "render/camera.h"

PONY_NS_BEGIN

namespace {
constexpr int kHypotheses = 4;
constexpr int kRawSize = 19;
// Orthant signs on (x, z) of the four hypotheses; y is zeroed (yaw only).
constexpr real kSigns[kHypotheses][3] = {{1, 0, 1}, {-1, 0, 1}, {-1, 0, -1}, {1, 0, -1}};
}  // namespace

Tensor hypothesis_probabilities(const Tensor& logits, int64_t iter, const ViewpointOptions& o) {
  const Shape& s = logits.shape();
  PONY_CHECK(s.ndim == 2 && s[1] == kHypotheses, "hypothesis_probabilities: logits must be [N,4], got ", s.str());
  const double inv_tau = std::clamp(double(iter) / double(o.temperature_scale) / o.rot_temp_scalar, 1.0, 100.0);
  const double u = double(o.uniform_until);
  const double w = u > 0 ? std::clamp(1.0 - (double(iter) - u) / u, 0.0, 1.0) : 0.0;
  Tensor p(s);
  for (int64_t n = 0; n < s[0]; ++n) {
    const real* l = logits.data() + n * kHypotheses;
    double m = -1e300, e[kHypotheses], sum = 0;
    for (int k = 0; k < kHypotheses; ++k) m = std::max(m, -double(l[k]) * inv_tau);
    for (int k = 0; k < kHypotheses; ++k) e[k] = std::exp(-double(l[k]) * inv_tau - m), sum += e[k];
    for (int k = 0; k < kHypotheses; ++k) p.data()[n * kHypotheses + k] = real(w * 0.25 + (1 - w) * e[k] / sum);
  }
  return p;
}

Viewpoint predict_viewpoint(Var raw, int64_t iter, const ViewpointOptions& o) {
  const Shape& s = raw.shape();
  PONY_CHECK(s.ndim == 2 && s[1] == kRawSize, "predict_viewpoint: raw pose must be [N,19], got ", s.str());
  const int64_t N = s[0];
  Tape& tape = *raw.tape;
  Viewpoint v;

  Var hyp = reshape(slice(raw, 1, 0, 16), {N, kHypotheses, 4});
  v.logits = reshape(slice(hyp, 2, 0, 1), {N, kHypotheses});
  // softplus with beta = ln2 / 0.5: softplus_beta(0) = 0.5.
  const real beta = real(std::log(2.0) / 0.5);
  Tensor signs(Shape{1, kHypotheses, 3});
  for (int k = 0; k < kHypotheses; ++k)
    for (int a = 0; a < 3; ++a) signs.data()[k * 3 + a] = kSigns[k][a];
  Var f = mul(softplus(slice(hyp, 2, 1, 4), beta), tape.constant(signs));
  v.forward = normalize(f);

  const double h = std::tan(o.fov_y_deg * M_PI / 360.0) * o.camera_distance;
  Tensor limit(Shape{1, 3}, {real(o.translation_limit[0] * h), real(o.translation_limit[1] * h),
                             real(o.translation_limit[2] * h)});
  v.translation = mul(tanh(slice(raw, 1, 16, 19)), tape.constant(limit));

  v.probabilities = hypothesis_probabilities(v.logits.value(), iter, o);
  v.selected.resize(size_t(N));
  Tensor gather_forward(Shape{N, 1, 3}), gather_logit(Shape{N, 1});
  for (int64_t n = 0; n < N; ++n) {
    const real* p = v.probabilities.data() + n * kHypotheses;
    const int k = int(std::max_element(p, p + kHypotheses) - p);  // first maximum on ties
    v.selected[size_t(n)] = k;
    for (int a = 0; a < 3; ++a) gather_forward.data()[n * 3 + a] = real(k);
    gather_logit.data()[n] = real(k);
  }
  Var f_sel = reshape(gather(v.forward, 1, tape.constant(gather_forward)), {N, 3});
  v.selected_logit = reshape(gather(v.logits, 1, tape.constant(gather_logit)), {N});

  Tensor up(Shape{1, 3}, {0, 1, 0});
  Var rotation = transpose(look_at_rotation(f_sel, tape.constant(up)), 1, 2);  // R = M^T
  Tensor offset(Shape{1, 3}, {0, 0, real(-o.camera_distance)});
  v.w2c = w2c_from_rt(rotation, add(v.translation, tape.constant(offset)));
  v.pose6 = concat({f_sel, v.translation}, 1);
  return v;
}

Var hypothesis_loss(const Viewpoint& v, const Tensor& target) {
  PONY_CHECK(target.shape() == v.selected_logit.shape(), "hypothesis_loss: target ", target.shape().str(),
             " vs selected logits ", v.selected_logit.shape().str());
  return mse_loss(v.selected_logit, v.selected_logit.tape->constant(target));
}

PONY_NS_END
