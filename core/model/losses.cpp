// losses.cpp: the section-9 objective (see losses.h). Targets, masks and weights are constants on
// the tape; everything that carries a gradient is composed of autodiff ops.
#include "core/model/losses.h"

#include <algorithm>
#include <cmath>
#include <span>
#include <vector>

#include "autodiff/error.h"
#include "autodiff/ops.h"

PONY_NS_BEGIN

namespace {

Var constant_like(Var on, const Tensor& t) { return on.tape->constant(t); }

// Mean over every axis but the first: [N, ...] -> [N].
Var per_frame_mean(Var x) {
  switch (x.ndim()) {
    case 2: return mean(x, {1});
    case 3: return mean(x, {1, 2});
    case 4: return mean(x, {1, 2, 3});
    case 5: return mean(x, {1, 2, 3, 4});
    default: PONY_CHECK(false, "losses: per-frame mean of a ", x.ndim(), "-d tensor");
  }
  return {};
}

// One channel of a channel-last [N,H,W,C] tensor, times `scale`: [N,H,W].
Tensor channel(const Tensor& t, int c, double scale) {
  const Shape& s = t.shape();
  const int64_t C = s[s.ndim - 1], n = t.numel() / C;
  std::vector<int64_t> dims;
  for (int i = 0; i + 1 < s.ndim; ++i) dims.push_back(s[i]);
  Tensor out{Shape(std::span<const int64_t>(dims))};
  for (int64_t i = 0; i < n; ++i) out[i] = real(double(t[i * C + c]) * scale);
  return out;
}

void check_same(const Shape& a, const Shape& b, const char* what_a, const char* what_b) {
  PONY_CHECK(a == b, "losses: ", what_a, " ", a.str(), " does not match ", what_b, " ", b.str());
}

// The temporal layout [B*T, rest...] -> [B, T, prod(rest)].
Var as_sequences(Var x, int B, int T, const char* what) {
  PONY_CHECK(B > 0 && T > 0 && x.ndim() >= 1 && x.shape()[0] == int64_t(B) * T, "losses: ", what, " ",
             x.shape().str(), " must have B*T = ", int64_t(B) * T, " rows (B = ", B, ", T = ", T, ")");
  return reshape(x, {int64_t(B), int64_t(T), -1});
}

}  // namespace

double LossResult::value(const std::string& name) const {
  for (const auto& [n, v] : terms)
    if (n == name) return v;
  PONY_CHECK(false, "LossResult: no term named '", name, "' was computed");
  return 0;
}

bool LossResult::has(const std::string& name) const {
  return std::any_of(terms.begin(), terms.end(), [&](const auto& t) { return t.first == name; });
}

Tensor binary_mask(const Tensor& mask) {
  Tensor out(mask.shape());
  for (int64_t i = 0; i < mask.numel(); ++i) out[i] = mask[i] > real(0.9) ? 1 : 0;
  return out;
}

Tensor intersection_mask(const Tensor& mask_pred, const Tensor& valid, const Tensor& gt_binary) {
  const Shape& s = mask_pred.shape();
  PONY_CHECK(s.ndim == 3, "intersection_mask: predicted mask must be [N,H,W], got ", s.str());
  check_same(valid.shape(), s, "valid mask", "predicted mask");
  check_same(gt_binary.shape(), s, "ground-truth mask", "predicted mask");
  const int64_t N = s[0], H = s[1], W = s[2];
  Tensor both(s), out(s);
  for (int64_t i = 0; i < both.numel(); ++i)
    both[i] = (mask_pred[i] * valid[i] > 0 && gt_binary[i] > real(0.5)) ? 1 : 0;
  // 3x3 average pool with zero padding (divisor 9) > 0.99: a pixel survives only when its whole
  // neighbourhood is inside, so the image border is eroded too.
  for (int64_t n = 0; n < N; ++n)
    for (int64_t y = 0; y < H; ++y)
      for (int64_t x = 0; x < W; ++x) {
        int count = 0;
        for (int64_t dy = -1; dy <= 1; ++dy)
          for (int64_t dx = -1; dx <= 1; ++dx) {
            const int64_t yy = y + dy, xx = x + dx;
            if (yy >= 0 && yy < H && xx >= 0 && xx < W) count += both[(n * H + yy) * W + xx] > 0;
          }
        out[(n * H + y) * W + x] = double(count) / 9.0 > 0.99 ? 1 : 0;
      }
  return out;
}

Var mask_l2_per_frame(Var mask_pred, const Tensor& valid, const Tensor& gt_binary) {
  check_same(valid.shape(), mask_pred.shape(), "valid mask", "predicted mask");
  check_same(gt_binary.shape(), mask_pred.shape(), "ground-truth mask", "predicted mask");
  Var d = sub(mul(mask_pred, constant_like(mask_pred, valid)), constant_like(mask_pred, gt_binary));
  return per_frame_mean(square(d));
}

Var mask_dt_per_frame(Var mask_pred, const Tensor& dt, double divisor) {
  Tensor dt_out = channel(dt, 1, 1.0 / divisor);
  check_same(dt_out.shape(), mask_pred.shape(), "dt (without channels)", "predicted mask");
  return per_frame_mean(mul(mask_pred, constant_like(mask_pred, dt_out)));
}

Var mask_inv_dt_per_frame(Var mask_pred, const Tensor& dt, double divisor) {
  Tensor dt_in = channel(dt, 0, 1.0 / divisor);
  check_same(dt_in.shape(), mask_pred.shape(), "dt (without channels)", "predicted mask");
  return per_frame_mean(mul(rsub(1, mask_pred), constant_like(mask_pred, dt_in)));
}

namespace {
// m [N,H,W] as [N,H,W,1] so that it broadcasts over the channels of x [N,H,W,C].
Var channel_mask(Var on, const Tensor& m) {
  const Shape& s = m.shape();
  return on.tape->constant(m.reshaped(Shape{s[0], s[1], s[2], 1}));
}
void check_masked(Var pred, const Tensor& target, const Tensor& m, const char* what) {
  check_same(target.shape(), pred.shape(), what, "its prediction");
  PONY_CHECK(pred.ndim() == 4 && m.shape().ndim == 3 && m.shape()[0] == pred.shape()[0] &&
                 m.shape()[1] == pred.shape()[1] && m.shape()[2] == pred.shape()[2],
             "losses: mask ", m.shape().str(), " does not cover ", what, " ", pred.shape().str());
}
}  // namespace

Var masked_l1_per_frame(Var pred, const Tensor& target, const Tensor& m) {
  check_masked(pred, target, m, "rgb target");
  return per_frame_mean(mul(abs(sub(pred, constant_like(pred, target))), channel_mask(pred, m)));
}

Var masked_mse_per_frame(Var pred, const Tensor& target, const Tensor& m) {
  check_masked(pred, target, m, "feature target");
  return per_frame_mean(mul(square(sub(pred, constant_like(pred, target))), channel_mask(pred, m)));
}

Var reweight_by_probability(Var per_frame, const Tensor& p_selected) {
  check_same(p_selected.shape(), per_frame.shape(), "p_selected", "per-frame loss");
  Tensor w(p_selected.shape());
  for (int64_t i = 0; i < w.numel(); ++i) w[i] = real(4) * p_selected[i];
  return mean(mul(per_frame, constant_like(per_frame, w)));
}

Var mean_square(Var x) { return mean(square(x)); }

Var second_order_smooth(Var x, int B, int T) {
  PONY_CHECK(T >= 3, "second_order_smooth: needs T >= 3 frames, got ", T);
  Var s = as_sequences(x, B, T, "second_order_smooth input");
  Var acc = add(sub(slice(s, 1, 2, T), mul(slice(s, 1, 1, T - 1), real(2))), slice(s, 1, 0, T - 2));
  return mean(square(acc));
}

Var first_order_smooth(Var x, int B, int T) {
  PONY_CHECK(T >= 2, "first_order_smooth: needs T >= 2 frames, got ", T);
  Var s = as_sequences(x, B, T, "first_order_smooth input");
  return mean(square(sub(slice(s, 1, 1, T), slice(s, 1, 0, T - 1))));
}

Var kl_divergence(Var mu, Var logvar) {
  check_same(logvar.shape(), mu.shape(), "logvar", "mu");
  PONY_CHECK(mu.ndim() == 2, "kl_divergence: mu must be [B,D], got ", mu.shape().str());
  Var inner = sub(sub(add(logvar, real(1)), square(mu)), exp(logvar));
  return mean(mul(sum(inner, {1}), real(-0.5)));
}

LossResult compute_losses(const LossInputs& in, const config::LossWeights& w, const LossOptions& o) {
  LossResult r;
  // `logged` is what the log shows; by default the term's own value.
  auto add_term = [&](const std::string& name, double weight, Var value, double logged = NAN) {
    r.terms.emplace_back(name, std::isnan(logged) ? double(value.item()) : logged);
    Var weighted = mul(value, real(weight));
    r.total = r.total.valid() ? add(r.total, weighted) : weighted;
  };

  // Reconstruction terms and the hypothesis target.
  if (in.render != nullptr && in.render->mask.valid()) {
    PONY_CHECK(in.batch != nullptr, "compute_losses: a render needs its FrameBatch");
    const FrameBatch& b = *in.batch;
    const RenderOutput& ro = *in.render;
    Var m_hat = ro.mask;
    const Shape& ms = m_hat.shape();
    PONY_CHECK(ms.ndim == 3 && ms[0] == b.frames() && ms[1] == b.H && ms[2] == b.W, "compute_losses: render mask ",
               ms.str(), " must be [N,H,W] = [", b.frames(), ",", b.H, ",", b.W, "]");
    check_same(b.mask.shape(), ms, "batch mask", "render mask");
    check_same(b.valid.shape(), ms, "batch valid mask", "render mask");
    check_same(in.p_selected.shape(), Shape{ms[0]}, "p_selected", "frames [N]");
    const double divisor = o.dt_divisor > 0 ? o.dt_divisor : double(b.W);
    const Tensor gt = binary_mask(b.mask);

    const int64_t N = ms[0];
    r.logit_target = Tensor(Shape{N});
    auto recon = [&](const std::string& name, double weight, double target_weight, Var per_frame) {
      const real* v = per_frame.data();
      double plain = 0;
      for (int64_t n = 0; n < N; ++n) r.logit_target[n] += real(target_weight * double(v[n])), plain += double(v[n]);
      // The log shows the plain mean over frames: the 4 p re-weighting grows as the hypotheses
      // sharpen, which would hide the fit's progress.
      add_term(name, weight, reweight_by_probability(per_frame, in.p_selected), plain / double(N));
    };
    if (w.mask != 0) recon("mask", w.mask, w.mask, mask_l2_per_frame(m_hat, b.valid, gt));
    if (w.mask_dt != 0) recon("mask_dt", w.mask_dt, w.mask_dt, mask_dt_per_frame(m_hat, b.dt, divisor));
    if (w.mask_inv_dt != 0)
      recon("mask_inv_dt", w.mask_inv_dt, w.mask_inv_dt, mask_inv_dt_per_frame(m_hat, b.dt, divisor));
    const bool want_rgb = w.rgb != 0 && ro.rgb.valid();
    const bool want_feat = w.feature != 0 && ro.feat.valid() && b.feat.numel() > 0;
    if (want_rgb || want_feat) {
      const Tensor m_tilde = intersection_mask(m_hat.value(), b.valid, gt);
      if (want_rgb) recon("rgb", w.rgb, w.rgb, masked_l1_per_frame(ro.rgb, b.rgb, m_tilde));
      if (want_feat)
        recon("feature", w.feature, w.feature * w.feature_in_logit, masked_mse_per_frame(ro.feat, b.feat, m_tilde));
    }
    if (w.logit != 0 && in.selected_logit.valid()) {
      check_same(in.selected_logit.shape(), Shape{N}, "selected logit", "frames [N]");
      add_term("logit", w.logit, mse_loss(in.selected_logit, in.selected_logit.tape->constant(r.logit_target)));
    }
  }

  if (w.eikonal != 0 && in.eikonal.valid()) add_term("eikonal", w.eikonal, in.eikonal);
  if (in.angles.valid()) {
    if (w.arti_reg != 0 && o.arti_reg_on) add_term("arti_reg", w.arti_reg, mean_square(in.angles));
    if (w.artivel_smooth != 0 && in.batch != nullptr && in.batch->T >= 3)
      add_term("artivel_smooth", w.artivel_smooth, second_order_smooth(in.angles, in.batch->B, in.batch->T));
  }
  if (w.deform_reg != 0 && in.deformation.valid()) add_term("deform_reg", w.deform_reg, mean_square(in.deformation));
  if (w.campose_smooth != 0 && in.pose6.valid() && in.batch != nullptr && in.batch->T >= 2)
    add_term("campose_smooth", w.campose_smooth, first_order_smooth(in.pose6, in.batch->B, in.batch->T));
  if (w.teacher != 0 && in.vae_angles.valid()) {
    check_same(in.teacher_angles.shape(), in.vae_angles.shape(), "teacher angles", "VAE angles");
    add_term("teacher", w.teacher, mean_square(sub(in.vae_angles, in.vae_angles.tape->constant(in.teacher_angles))));
  }
  if (w.kld != 0 && in.mu.valid()) add_term("kld", w.kld, kl_divergence(in.mu, in.logvar));

  PONY_CHECK(r.total.valid(), "compute_losses: no loss term was computed (every input empty or weight 0)");
  return r;
}

PONY_NS_END
