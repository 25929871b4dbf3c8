// deformation.cpp: f_dV with per-sequence averaging (see deformation.h).
#include "core/model/deformation.h"

#include "autodiff/ops.h"

PONY_NS_BEGIN

namespace {
constexpr double kPi = 3.14159265358979323846;
}

DeformationOptions deformation_options(const config::FieldConfig& deform, const config::EncoderConfig& encoder,
                                       const config::SdfConfig& sdf) {
  DeformationOptions o;
  o.width = deform.width;
  o.layers = deform.layers;
  o.frequencies = deform.frequencies;
  o.symmetric = deform.symmetric;
  o.feat_dim = encoder.feature_dim;
  o.spatial_scale = sdf.spatial_scale;
  return o;
}

Deformation::Deformation(ParamScope scope, const DeformationOptions& o, Rng& rng) : o_(o) {
  PONY_CHECK(o.width >= 1 && o.layers >= 1 && o.frequencies >= 0 && o.feat_dim >= 1, "Deformation: width ",
             o.width, ", layers ", o.layers, ", frequencies ", o.frequencies, ", feat_dim ", o.feat_dim,
             ": expected width, layers, feat_dim >= 1");
  CoordMLPOptions m;
  m.in = 3;
  m.out = 3;
  m.num_layers = o.layers;
  m.hidden = o.width;
  m.harmonics = o.frequencies;
  m.base_freq = real(0.9 * 2 * kPi / o.spatial_scale);
  m.feat_dim = o.feat_dim;
  m.symmetrize = o.symmetric;
  mlp_ = CoordMLP(scope, m, rng);
}

Var Deformation::deform(const ParamVars& pv, Var base, Var feat, int B, int T) const {
  PONY_CHECK(B >= 1 && T >= 1, "Deformation::deform: B ", B, ", T ", T, ", expected >= 1");
  PONY_CHECK(base.valid() && base.ndim() == 2 && base.shape()[1] == 3, "Deformation::deform: base vertices ",
             base.valid() ? base.shape().str() : std::string("(empty)"), ", expected [V,3]");
  const int64_t N = int64_t(B) * T, V = base.shape()[0];
  PONY_CHECK(feat.valid() && feat.ndim() == 2 && feat.shape()[0] == N && feat.shape()[1] == o_.feat_dim,
             "Deformation::deform: feat_key ", feat.valid() ? feat.shape().str() : std::string("(empty)"),
             ", expected [", N, ",", o_.feat_dim, "] (B ", B, " x T ", T, ")");
  const real s = real(o_.output_scale);
  if (o_.averaging == DeformAveraging::kFeature) {
    Var f = T > 1 ? mean(reshape(feat, {B, T, o_.feat_dim}), {1}) : feat;  // [B,F]
    Var x = expand(unsqueeze(base, 0), Shape{B, V, 3});
    Var d = mul(mlp_.forward(pv, x, f), s);  // [B,V,3]
    if (T == 1) return d;
    return reshape(expand(unsqueeze(d, 1), Shape{B, T, V, 3}), {N, V, 3});
  }
  Var x = expand(unsqueeze(base, 0), Shape{N, V, 3});
  Var d = mul(mlp_.forward(pv, x, feat), s);  // [N,V,3]
  if (T == 1) return d;
  Var avg = mean(reshape(d, {B, T, V, 3}), {1}, true);  // [B,1,V,3]
  return reshape(expand(avg, Shape{B, T, V, 3}), {N, V, 3});
}

PONY_NS_END
