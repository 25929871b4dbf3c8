// appearance.h: the texture field f_a, the feature field psi and the light MLP (REFERENCE.md
// section 3), registered under the parameter scopes "texture", "feature_field" and "light".
//
// Shapes: canonical points [P,3] (base-mesh positions, before deformation and articulation);
// per-point conditioning features [P,F] (the feat_out row of each point's view); feat_out [N,F].
//   albedo(x, f)  [P,3]: channels 0-2 of sigmoid(CoordMLP(x, f)), 9 outputs (the other 6 are the
//                        reference's unused ks / normal channels; they stay to keep its size);
//   features(x)   [P,16]: sigmoid(CoordMLP(x)), not image-conditioned;
//   light(feat)   [N,5]: o = sigmoid(MLP(feat)) -> (normalize(2 o0 - 1, 0.5, 2 o1 - 1), ka = o2,
//                        kd = 0.5 + 0.5 o3), the layout render/shading.h's shade_diffuse reads.
// Coordinate embeddings use w_0 = 0.9 * 2 pi / 7 with the raw point first. The light MLP's hidden
// width is the feature width (256 at the paper preset, as the reference).
#pragma once
#include <cstdint>

#include "core/config/run_config.h"
#include "nn/mlp.h"

PONY_NS_BEGIN

struct AppearanceOptions {
  config::FieldConfig texture{256, 8, 10, true};
  config::FieldConfig feature_field{256, 5, 8, false};
  int light_layers = 5;
  int64_t feature_dim = 256;  // feat_out
  int64_t feature_channels = 16;
};

// The appearance options of a run configuration.
AppearanceOptions appearance_options(const config::RunConfig& c);

class Appearance {
 public:
  static constexpr int kTextureOutputs = 9;
  static constexpr double kCoordFrequency = 0.9 * 2 * 3.14159265358979323846 / 7;

  Appearance(ParamStore& store, const AppearanceOptions& o, Rng& rng);

  Var albedo(const ParamVars& pv, Var canonical, Var point_features) const;  // [P,3]
  Var features(const ParamVars& pv, Var canonical) const;                    // [P,16]
  Var light(const ParamVars& pv, Var feat_out) const;                        // [N,5]
  const AppearanceOptions& options() const { return o_; }
  ParamStore& store() const { return *store_; }

 private:
  ParamStore* store_;
  AppearanceOptions o_;
  CoordMLP texture_, feature_field_;
  MLP light_;
};

PONY_NS_END
