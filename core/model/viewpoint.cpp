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
// The hypothesis whose orthant is k's with x negated (the image mirror), or -1 if none.
constexpr int mirrored_hypothesis(int k) {
  for (int j = 0; j < kHypotheses; ++j)
    if (kSigns[j][0] == -kSigns[k][0] && kSigns[j][1] == kSigns[k][1] && kSigns[j][2] == kSigns[k][2]) return j;
  return -1;
}
// mirror_pose_raw relies on the orthants coming in mirrored pairs.
constexpr bool orthants_pair_under_the_mirror() {
  for (int k = 0; k < kHypotheses; ++k)
    if (mirrored_hypothesis(k) < 0 || mirrored_hypothesis(k) == k || mirrored_hypothesis(mirrored_hypothesis(k)) != k)
      return false;
  return true;
}
static_assert(orthants_pair_under_the_mirror());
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

namespace {
// A uniformly random permutation of 0..n-1 (Fisher-Yates on the run's generator).
std::vector<int64_t> permutation(int64_t n, Rng& rng) {
  std::vector<int64_t> p(static_cast<size_t>(n));
  for (int64_t i = 0; i < n; ++i) p[size_t(i)] = i;
  for (int64_t i = n - 1; i > 0; --i) {
    const int64_t j = std::min<int64_t>(i, int64_t(rng.uniform() * double(i + 1)));
    std::swap(p[size_t(i)], p[size_t(j)]);
  }
  return p;
}
}  // namespace

std::vector<int32_t> select_hypotheses(const Tensor& probabilities, int64_t iter, const ViewpointOptions& o,
                                       const HypothesisDraw& draw, int64_t* explored) {
  const int64_t N = probabilities.shape()[0];
  std::vector<int32_t> selected(static_cast<size_t>(N));
  for (int64_t n = 0; n < N; ++n) {
    const real* p = probabilities.data() + n * kHypotheses;
    selected[size_t(n)] = int32_t(std::max_element(p, p + kHypotheses) - p);  // first maximum on ties
  }
  int64_t count = 0;
  if (draw.rng) {
    const int64_t total = draw.total > 0 ? draw.total : N;
    PONY_CHECK(draw.offset >= 0 && draw.offset + N <= total, "select_hypotheses: frames [", draw.offset, ", ",
               draw.offset + N, ") are outside the batch of ", total);
    PONY_CHECK(o.best_ramp > 0 && o.best_cap >= 0 && o.best_cap <= 1, "select_hypotheses: best_ramp must be > 0 and ",
               "best_cap in [0, 1], got ", o.best_ramp, " and ", o.best_cap);
    const double fraction = std::clamp(double(iter - o.best_start) / double(o.best_ramp), 0.0, o.best_cap);
    // As the reference: randperm(N) % 4 spreads the random picks evenly, and a second randperm
    // below fraction * N marks the frames that keep argmax.
    const std::vector<int64_t> spread = permutation(total, *draw.rng), keep = permutation(total, *draw.rng);
    for (int64_t n = 0; n < N; ++n) {
      const size_t g = size_t(draw.offset + n);
      if (!(double(keep[g]) / double(total) < fraction)) {
        selected[size_t(n)] = int32_t(spread[g] % kHypotheses);
        ++count;
      }
    }
  }
  if (explored) *explored = count;
  return selected;
}

Viewpoint predict_viewpoint(Var raw, int64_t iter, const ViewpointOptions& o, const HypothesisDraw& draw) {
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
  v.selected = select_hypotheses(v.probabilities, iter, o, draw, &v.explored);
  Tensor gather_forward(Shape{N, 1, 3}), gather_logit(Shape{N, 1});
  for (int64_t n = 0; n < N; ++n) {
    const int k = v.selected[size_t(n)];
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

Var mirror_pose_raw(Var raw) {
  const Shape& s = raw.shape();
  PONY_CHECK(s.ndim == 2 && s[1] == kRawSize, "mirror_pose_raw: raw pose must be [N,19], got ", s.str());
  // Hypothesis k's block [logit, forward magnitudes] of the mirrored pose is the mirrored one's.
  auto block = [&](int k) {
    const int j = mirrored_hypothesis(k);
    return slice(raw, 1, 4 * j, 4 * j + 4);
  };
  return concat({block(0), block(1), block(2), block(3), mul(slice(raw, 1, 16, 17), real(-1)), slice(raw, 1, 17, 19)},
                1);
}

Tensor Viewpoint::selected_probabilities() const {
  const int64_t N = int64_t(selected.size());
  PONY_CHECK(probabilities.numel() == N * kHypotheses, "Viewpoint: ", probabilities.numel(), " probabilities for ", N,
             " selected hypotheses");
  Tensor p(Shape{N});
  for (int64_t n = 0; n < N; ++n) p[n] = probabilities[n * kHypotheses + selected[size_t(n)]];
  return p;
}

Var hypothesis_loss(const Viewpoint& v, const Tensor& target) {
  PONY_CHECK(target.shape() == v.selected_logit.shape(), "hypothesis_loss: target ", target.shape().str(),
             " vs selected logits ", v.selected_logit.shape().str());
  return mse_loss(v.selected_logit, v.selected_logit.tape->constant(target));
}

PONY_NS_END
