// deformation.h: the instance deformation f_dV of REFERENCE.md section 3 (parameters under the
// scope given, normally "deform").
//
// dV = 0.1 * CoordMLP(m(p_base), feat_key): the base vertex mirrored as (|x|, y, z) (the output is
// not reflected back), 10-frequency harmonic embedding (63-d, c = 0.9 2pi / 7), a biased in_layer,
// then ReLU over [in_layer(emb), feat_key] and `layers` bias-free linears (the last one to 3).
// Every frame of a sequence gets the same dV, in one of two ways:
//   kOutput  (default, the code's force_avg_deform): dV for every frame's feature, then the mean
//            over the T frames of each sequence; N*V MLP queries;
//   kFeature (the paper's phi-bar, REFERENCE 13.3): the mean of feat_key over each sequence's
//            frames conditions one query per sequence; B*V queries, T times cheaper.
// Shapes: base vertices [V,3], feat_key [N,F] with N = B*T sequence-major -> dV [N,V,3].
#pragma once
#include <cstdint>

#include "core/config/run_config.h"
#include "nn/mlp.h"

PONY_NS_BEGIN

enum class DeformAveraging { kOutput, kFeature };

struct DeformationOptions {
  int width = 256;
  int layers = 5;          // after the in_layer, output layer included
  int frequencies = 10;
  bool symmetric = true;
  int64_t feat_dim = 256;
  double output_scale = 0.1;
  double spatial_scale = 7;  // harmonic base frequency 0.9 * 2 pi / scale
  DeformAveraging averaging = DeformAveraging::kOutput;
};

DeformationOptions deformation_options(const config::FieldConfig& deform, const config::EncoderConfig& encoder,
                                       const config::SdfConfig& sdf);

class Deformation {
 public:
  Deformation() = default;
  Deformation(ParamScope scope, const DeformationOptions& o, Rng& rng);
  Var deform(const ParamVars& pv, Var base_vertices, Var feat_key, int B, int T) const;
  const DeformationOptions& options() const { return o_; }

 private:
  DeformationOptions o_;
  CoordMLP mlp_;
};

PONY_NS_END
