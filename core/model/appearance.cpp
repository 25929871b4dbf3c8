// appearance.cpp: texture, feature field and light; see appearance.h.
#include "core/model/appearance.h"

#include "autodiff/ops.h"

PONY_NS_BEGIN

AppearanceOptions appearance_options(const config::RunConfig& c) {
  AppearanceOptions o;
  o.texture = c.texture;
  o.feature_field = c.feature_field;
  o.light_layers = c.light_layers;
  o.feature_dim = c.encoder.feature_dim;
  return o;
}

namespace {
CoordMLPOptions field_options(const config::FieldConfig& f, int64_t out, int64_t feat_dim, const char* name) {
  PONY_CHECK(f.width >= 1 && f.layers >= 1 && f.frequencies >= 0, "appearance: ", name, " needs width >= 1, layers >= 1 ",
             "and frequencies >= 0, got width ", f.width, ", layers ", f.layers, ", frequencies ", f.frequencies);
  CoordMLPOptions o;
  o.in = 3;
  o.out = out;
  o.num_layers = f.layers;
  o.hidden = f.width;
  o.harmonics = f.frequencies;
  o.base_freq = real(Appearance::kCoordFrequency);
  o.concat_input = true;
  o.feat_dim = feat_dim;
  o.symmetrize = f.symmetric;
  o.out_act = Activation::kSigmoid;
  return o;
}
}  // namespace

Appearance::Appearance(ParamStore& store, const AppearanceOptions& o, Rng& rng) : store_(&store), o_(o) {
  PONY_CHECK(o.feature_dim >= 1 && o.light_layers >= 1 && o.feature_channels >= 1, "appearance: feature_dim ",
             o.feature_dim, ", light_layers ", o.light_layers, ", feature_channels ", o.feature_channels,
             " must be positive");
  texture_ = CoordMLP(store.scope("texture"), field_options(o.texture, kTextureOutputs, o.feature_dim, "texture"), rng);
  feature_field_ =
      CoordMLP(store.scope("feature_field"), field_options(o.feature_field, o.feature_channels, 0, "feature_field"), rng);
  light_ = MLP(store.scope("light"), {o.feature_dim, 4, o.light_layers, o.feature_dim, 0, Activation::kSigmoid}, rng);
}

Var Appearance::albedo(const ParamVars& pv, Var canonical, Var point_features) const {
  PONY_CHECK(point_features.valid() && point_features.ndim() == 2 && canonical.valid() && canonical.ndim() == 2 &&
                 point_features.shape()[0] == canonical.shape()[0],
             "Appearance::albedo: points ", canonical.valid() ? canonical.shape().str() : std::string("(empty)"),
             " and features ", point_features.valid() ? point_features.shape().str() : std::string("(empty)"),
             ", expected [P,3] and [P,", o_.feature_dim, "]");
  return slice(texture_.forward(pv, canonical, point_features), 1, 0, 3);
}

Var Appearance::features(const ParamVars& pv, Var canonical) const { return feature_field_.forward(pv, canonical); }

Var Appearance::light(const ParamVars& pv, Var feat_out) const {
  PONY_CHECK(feat_out.valid() && feat_out.ndim() == 2 && feat_out.shape()[1] == o_.feature_dim,
             "Appearance::light: feat_out ", feat_out.valid() ? feat_out.shape().str() : std::string("(empty)"),
             ", expected [N,", o_.feature_dim, "]");
  const int64_t N = feat_out.shape()[0];
  Var o = light_.forward(pv, feat_out);  // [N,4] in (0,1)
  Tape& t = pv.tape();
  Var half = expand(t.constant(Tensor(Shape{1, 1}, {real(0.5)})), Shape{N, 1});
  Var dir = normalize(concat({slice(o, 1, 0, 1) * real(2) - real(1), half, slice(o, 1, 1, 2) * real(2) - real(1)}, 1));
  Var ka = slice(o, 1, 2, 3);
  Var kd = slice(o, 1, 3, 4) * real(0.5) + real(0.5);
  return concat({dir, ka, kd}, 1);
}

PONY_NS_END
