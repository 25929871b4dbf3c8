// shape_model.cpp: ShapeModel and shape_forward (see shape_model.h).
#include "core/model/shape_model.h"

#include "autodiff/ops.h"

PONY_NS_BEGIN

ShapeModelOptions shape_model_options(const config::RunConfig& c) {
  ShapeModelOptions o;
  o.sdf = base_shape_options(c.sdf);
  o.deform = deformation_options(c.deform, c.encoder, c.sdf);
  o.articulation = articulation_options(c);
  o.skeleton.legs_to_body = c.skeleton.legs_to_body;
  o.schedule.articulation_iter = c.schedule.articulation_iter;
  o.schedule.attach_legs_iter = c.schedule.attach_legs_iter;
  o.schedule.deform_iter = c.schedule.deform_iter;
  o.schedule.fine_grid_iter = c.schedule.fine_grid_iter;
  o.schedule.grid_res = c.sdf.grid_res;
  o.schedule.grid_res_coarse = c.sdf.grid_res_coarse;
  return o;
}

ShapeModel::ShapeModel(ParamStore& store, const ShapeModelOptions& o, Rng& rng)
    : base(store.scope("sdf"), o.sdf, rng),
      deformation(store.scope("deform"), o.deform, rng),
      articulation(store.scope("articulation"), o.articulation, rng),
      o_(o) {}

int ShapeModel::grid_resolution(int64_t iter) const {
  return iter < o_.schedule.fine_grid_iter ? o_.schedule.grid_res_coarse : o_.schedule.grid_res;
}

PosedMeshes shape_forward(const ParamVars& pv, const ShapeModel& model, const BaseMesh& base,
                          const EncoderOutput& encoder, Var w2c, const Perspective& perspective, int B, int T,
                          int64_t iter, PosingState* state, const ArticulateFn& articulate,
                          const AdjustAnglesFn& adjust) {
  const ShapeSchedule& s = model.options().schedule;
  PONY_CHECK(base.num_vertices() > 0, "shape_forward: the base mesh is empty");
  PONY_CHECK(B >= 1 && T >= 1, "shape_forward: B ", B, ", T ", T, ", expected >= 1");
  const int64_t N = int64_t(B) * T, V = base.num_vertices();
  PONY_CHECK(w2c.valid() && w2c.shape() == Shape({N, 4, 4}), "shape_forward: w2c ",
             w2c.valid() ? w2c.shape().str() : std::string("(empty)"), ", expected [", N, ",4,4]");
  Tape& tape = pv.tape();
  Var dv = iter >= s.deform_iter ? model.deformation.deform(pv, base.vertices, encoder.feat_key, B, T)
                                 : tape.constant(Tensor(Shape{N, V, 3}));
  Var instance = add(unsqueeze(base.vertices, 0), dv);
  SkeletonOptions so = model.options().skeleton;
  so.attach_legs = iter >= s.attach_legs_iter;
  PosingState st = estimate_posing(instance.value(), B, T, so);
  Var angles;
  if (articulate)
    angles = articulate(st);
  else if (iter >= s.articulation_iter) {
    angles = model.articulation.forward(pv, encoder.feat_key, encoder.tokens, st.rest_bones, w2c.value(), perspective);
    if (adjust) angles = adjust(angles, instance.value(), st);
  }
  PosedMeshes out = pose_meshes(dv, instance, angles, st);
  if (state) *state = std::move(st);
  return out;
}

PONY_NS_END
