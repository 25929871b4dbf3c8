// shape_model.h: the model's shape side in one object, and its forward pass (REFERENCE.md
// sections 2, 3, 6): base shape, instance deformation, skeleton, articulation, posing.
//
// ShapeModel registers its parameters in the store under "sdf", "deform" and "articulation".
// A step calls, in order:
//   BaseMesh base = model.base.extract(pv, model.grid_resolution(iter), jitter_u);   // u: training draw
//   PosedMeshes m = shape_forward(pv, model, base, encoder_out, viewpoint.w2c, perspective, B, T, iter);
//   Var eik = model.base.eikonal(pv, base, rng);                                      // if weighted
// shape_forward, with N = B*T frames sequence-major (n = b*T + t):
//   - dV = model.deformation.deform(base.vertices, feat_key, B, T) from schedule.deform_iter on,
//     zeros before (a constant, so deform_reg is 0);
//   - instance = base + dV [N,V,3];
//   - per-sequence skeleton on the instance mesh (no gradient), legs attached from
//     schedule.attach_legs_iter (the reference switches at the next epoch boundary; we switch at
//     the iteration), skinning weights and rest frames (constants);
//   - from schedule.articulation_iter on: angles = model.articulation(feat_key, tokens, rest
//     bones, w2c's value), LBS and posed bones; before: angles empty, posed = instance.
// w2c is only read (detached), as the reference's bone projection is.
#pragma once
#include <cstdint>
#include <functional>

#include "core/config/run_config.h"
#include "core/model/articulation.h"
#include "core/model/base_shape.h"
#include "core/model/deformation.h"
#include "core/model/model_types.h"
#include "core/model/posing.h"

PONY_NS_BEGIN

struct ShapeSchedule {
  int64_t articulation_iter = 10000;
  int64_t attach_legs_iter = 60000;
  int64_t deform_iter = 90000;
  int64_t fine_grid_iter = 100000;
  int grid_res = 256;
  int grid_res_coarse = 128;
};

struct ShapeModelOptions {
  BaseShapeOptions sdf;
  DeformationOptions deform;
  ArticulationOptions articulation;
  SkeletonOptions skeleton;  // attach_legs is set per iteration from the schedule
  ShapeSchedule schedule;
};

ShapeModelOptions shape_model_options(const config::RunConfig& c);

class ShapeModel {
 public:
  ShapeModel(ParamStore& store, const ShapeModelOptions& o, Rng& rng);
  // grid_res_coarse before schedule.fine_grid_iter, grid_res from then on.
  int grid_resolution(int64_t iter) const;
  const ShapeModelOptions& options() const { return o_; }

  BaseShape base;
  Deformation deformation;
  ArticulationNetwork articulation;

 private:
  ShapeModelOptions o_;
};

// Where bone angles [N,20,3] come from instead of the articulation network (the motion VAE's
// decoded angles in stage 2's render losses); called with the estimated posing state.
using ArticulateFn = std::function<Var(const PosingState&)>;
// Changes the articulation network's angles before posing (the leg-swap hypotheses, leg_swap.h);
// called with the angles, the unposed instance meshes' values [N,V,3] and the posing state.
using AdjustAnglesFn = std::function<Var(Var angles, const Tensor& instance, const PosingState&)>;

// See the header comment. `state`, if given, receives the skeletons, rest pose and weights (for
// export and the motion VAE's inputs). `articulate`, if given, replaces the articulation network
// whatever the iteration; `adjust`, if given, changes the network's angles (not `articulate`'s).
PosedMeshes shape_forward(const ParamVars& pv, const ShapeModel& model, const BaseMesh& base,
                          const EncoderOutput& encoder, Var w2c, const Perspective& perspective, int B, int T,
                          int64_t iter, PosingState* state = nullptr, const ArticulateFn& articulate = nullptr,
                          const AdjustAnglesFn& adjust = nullptr);

PONY_NS_END
