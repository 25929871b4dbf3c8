// shape_cases.cpp: finite-difference checks of the shape side (base_shape.h, deformation.h,
// articulation.h, posing.h, leg_swap.h, shape_model.h) at tiny sizes: widths 4-8, grid 16, a few
// vertices.
// Module cases take every parameter of their store as a checked input (a perturbed copy, so that
// zero biases and unit norms are not special points), as nn/cases/layer_cases.cpp does.
//
// Kinks: inputs are re-drawn until every kinked pre-activation that carries a gradient (relu,
// abs, step, fused linear+ReLU) lies at least kMargin from 0. The SDF cases also need every grid
// SDF value at least kSignMargin from 0, so that no finite-difference step changes the surface
// topology (which would change the output's size). The skeleton heuristic has no gradient, so
// the posing cases fix the skeleton from a separate rest mesh and check the LBS part.
#include <cmath>
#include <functional>
#include <limits>
#include <memory>
#include <string>
#include <vector>

#include "autodiff/cases/cases.h"
#include "autodiff/ops.h"
#include "core/model/cases/model_cases.h"
#include "core/model/leg_swap.h"
#include "core/model/shape_model.h"
#include "nn/fused_linear.h"
#include "nn/cases/kink_distance.h"

PONY_NS_BEGIN

namespace {

constexpr double kMargin = 2e-3;
constexpr double kSignMargin = 1e-2;

using Maker = std::function<std::vector<Tensor>(const std::string& seed)>;
using ModuleFn = std::function<Var(const ParamVars& pv, std::span<const Var> data)>;
// Extra acceptance test of drawn inputs (run on a tape of the case); true = accept.
using Accept = std::function<bool(const ParamVars& pv, std::span<const Var> data)>;

std::vector<Tensor> param_inputs(ParamStore& s, const std::string& seed, double stddev) {
  std::vector<Tensor> out;
  int k = 1000;
  for (const Param& p : s) {
    Tensor v = p.value_tensor();
    const Tensor n = case_randn(seed, k++, p.shape(), stddev);
    for (int64_t i = 0; i < v.numel(); ++i) v[i] += n[i];
    out.push_back(std::move(v));
  }
  return out;
}

// Inputs = make_data(seed) (checked where data_diff says) then every parameter of `store` (all
// checked), re-drawn until clear of kinks and accepted.
void add_module_case(GradcheckRegistry& r, const std::string& name, std::shared_ptr<ParamStore> store,
                     const Maker& make_data, std::vector<bool> data_diff, ModuleFn f, Accept accept = {},
                     double param_noise = 0.2) {
  store->finalize();
  const size_t nd = make_data(name).size();
  if (data_diff.empty()) data_diff.assign(nd, true);
  std::vector<bool> diff = data_diff;
  diff.resize(nd + store->size(), true);
  GradcheckFn fn = [store, f, nd](Tape& t, std::span<const Var> in) {
    const ParamVars pv(t, *store, in.subspan(nd));
    return f(pv, in.first(nd));
  };
  std::vector<Tensor> inputs;
  for (int attempt = 0; attempt < 200; ++attempt) {
    const std::string seed = attempt ? name + "#" + std::to_string(attempt) : name;
    inputs = make_data(seed);
    for (Tensor& p : param_inputs(*store, seed, param_noise)) inputs.push_back(std::move(p));
    Tape t;
    std::vector<Var> vs;
    for (const Tensor& x : inputs) vs.push_back(t.input(x, true));
    try {
      fn(t, vs);
      const ParamVars pv(t, *store, std::span<const Var>(vs).subspan(nd));
      if (kink_distance(t, KinkScan{true, true, false, true}) >= kMargin && (!accept || accept(pv, std::span<const Var>(vs).first(nd)))) break;
    } catch (const Error&) {  // e.g. an SDF without a surface: draw again
    }
  }
  r.push_back({name, std::move(inputs), std::move(diff), std::move(fn)});
}

Maker randn_inputs(std::vector<Shape> shapes, double stddev = 1.0) {
  return [shapes, stddev](const std::string& seed) {
    std::vector<Tensor> v;
    for (size_t i = 0; i < shapes.size(); ++i) v.push_back(case_randn(seed, int(i), shapes[i], stddev));
    return v;
  };
}

Maker no_inputs() {
  return [](const std::string&) { return std::vector<Tensor>{}; };
}

// A quadruped-like point cloud (body along z, four legs below), V = 40 points.
Tensor quadruped_points() {
  Tensor v(Shape{40, 3});
  Rng rng(7);
  int i = 0;
  for (; i < 24; ++i) {
    v[3 * i + 0] = real(rng.uniform(-0.4, 0.4));
    v[3 * i + 1] = real(rng.uniform(0.0, 0.6));
    v[3 * i + 2] = real(rng.uniform(-2.0, 2.0));
  }
  const double legs[4][2] = {{0.4, 1.5}, {0.4, -1.5}, {-0.4, -1.5}, {-0.4, 1.5}};
  for (int q = 0; q < 4; ++q)
    for (int k = 0; k < 4; ++k, ++i) {
      v[3 * i + 0] = real(legs[q][0]);
      v[3 * i + 1] = real(-0.3 - 0.4 * k);
      v[3 * i + 2] = real(legs[q][1] + 0.02 * k);
    }
  return v;
}

BaseShapeOptions tiny_sdf(bool sparse) {
  BaseShapeOptions o;
  o.width = 6;
  o.hidden_layers = 1;
  o.frequencies = 2;
  o.sparse_gradient = sparse;
  return o;
}

// Every grid SDF value at least kSignMargin from 0.
bool clear_of_signs(const BaseShape& shape, const ParamVars& pv, int res) {
  NoGradGuard g;
  Var s = shape.sdf(pv, pv.tape().constant(shape.grid(res).vertices));
  for (int64_t i = 0; i < s.numel(); ++i)
    if (std::abs(double(s.data()[i])) < kSignMargin) return false;
  return true;
}

void add_base_shape_cases(GradcheckRegistry& r) {
  for (bool sparse : {true, false}) {
    for (double u : {0.0, 0.2}) {
      auto store = std::make_shared<ParamStore>();
      Rng rng(11);
      auto shape = std::make_shared<BaseShape>(store->scope("sdf"), tiny_sdf(sparse), rng);
      const std::string name = std::string("shape/sdf_extract/") + (sparse ? "sparse" : "dense") + (u != 0 ? "_jitter" : "");
      add_module_case(
          r, name, store, no_inputs(), {},
          [shape, u](const ParamVars& pv, std::span<const Var>) { return shape->extract(pv, 16, u).vertices; },
          [shape](const ParamVars& pv, std::span<const Var>) { return clear_of_signs(*shape, pv, 16); }, 0.1);
    }
  }
  {
    auto store = std::make_shared<ParamStore>();
    Rng rng(12);
    auto shape = std::make_shared<BaseShape>(store->scope("sdf"), tiny_sdf(true), rng);
    add_module_case(r, "shape/eikonal", store, randn_inputs({Shape{6, 3}}), {false},
                    [shape](const ParamVars& pv, std::span<const Var> d) {
                      BaseMesh mesh;
                      mesh.vertices = d[0];
                      Rng points(5);
                      return shape->eikonal(pv, mesh, points, 8, 4);
                    });
  }
}

DeformationOptions tiny_deform(DeformAveraging avg) {
  DeformationOptions o;
  o.width = 6;
  o.layers = 3;
  o.frequencies = 2;
  o.feat_dim = 3;
  o.averaging = avg;
  return o;
}

void add_deformation_cases(GradcheckRegistry& r) {
  for (DeformAveraging avg : {DeformAveraging::kOutput, DeformAveraging::kFeature}) {
    auto store = std::make_shared<ParamStore>();
    Rng rng(21);
    auto def = std::make_shared<Deformation>(store->scope("deform"), tiny_deform(avg), rng);
    const std::string name = std::string("shape/deform/") + (avg == DeformAveraging::kOutput ? "output_avg" : "feature_avg");
    add_module_case(r, name, store, randn_inputs({Shape{4, 3}, Shape{6, 3}}), {},
                    [def](const ParamVars& pv, std::span<const Var> d) { return def->deform(pv, d[0], d[1], 2, 3); });
  }
}

ArticulationOptions tiny_articulation() {
  ArticulationOptions o;
  o.dim = 8;
  o.blocks = 1;
  o.heads = 2;
  o.mlp_dim = 8;
  o.position_frequencies = 2;
  o.feat_dim = 4;
  o.token_dim = 5;
  return o;
}

// w2c [N,4,4]: a yaw of 0.3 n, the object 10 units in front.
Tensor test_w2c(int64_t N) {
  Tensor w(Shape{N, 4, 4});
  for (int64_t n = 0; n < N; ++n) {
    const double a = 0.3 * double(n), c = std::cos(a), s = std::sin(a);
    const double m[16] = {c, 0, s, 0, 0, 1, 0, 0.1, -s, 0, c, -10, 0, 0, 0, 1};
    for (int k = 0; k < 16; ++k) w[16 * n + k] = real(m[k]);
  }
  return w;
}

void add_articulation_cases(GradcheckRegistry& r) {
  const Tensor q = quadruped_points();
  const PosingState st = estimate_posing(Tensor(Shape{1, 40, 3}, std::span<const real>(q.data(), 120)), 1, 1);
  Tensor bones(Shape{2, 20, 2, 3});
  for (int n = 0; n < 2; ++n)
    for (int64_t i = 0; i < 120; ++i) bones[n * 120 + i] = st.rest_bones[i] * real(n ? 0.8 : 1.0);
  const Tensor w2c = test_w2c(2);
  auto add = [&](const std::string& name, const ArticulationOptions& o, int64_t grid, uint64_t seed) {
    auto store = std::make_shared<ParamStore>();
    Rng rng(seed);
    auto net = std::make_shared<ArticulationNetwork>(store->scope("articulation"), o, rng);
    add_module_case(r, name, store, randn_inputs({Shape{2, 4}, Shape{2, grid, grid, 5}}), {},
                    [net, bones, w2c](const ParamVars& pv, std::span<const Var> d) {
                      return net->forward(pv, d[0], d[1], bones, w2c, Perspective{});
                    });
  };
  for (bool extra : {false, true}) {
    ArticulationOptions o = tiny_articulation();
    o.constraints.extra_constraints = extra;
    add(std::string("shape/articulation") + (extra ? "/extra_constraints" : ""), o, 3, 31);
  }
  // Image tokens: a 2 x 2 grid pooled from a 4 x 4 token map joins the bone tokens.
  ArticulationOptions o = tiny_articulation();
  o.image_tokens = 2;
  add("shape/articulation/image_tokens", o, 4, 37);
}

void add_posing_cases(GradcheckRegistry& r) {
  Tensor rest3(Shape{2, 40, 3});
  const Tensor q = quadruped_points();
  for (int n = 0; n < 2; ++n)
    for (int64_t i = 0; i < 120; ++i) rest3[n * 120 + i] = q[i];
  auto st = std::make_shared<PosingState>(estimate_posing(rest3, 1, 2));
  r.push_back({"shape/posing/lbs", {case_randn("shape/posing/lbs", 0, Shape{2, 20, 3}, 0.5),
                                    case_randn("shape/posing/lbs", 1, Shape{2, 40, 3})},
               {},
               [st](Tape& t, std::span<const Var> in) {
                 const PosedMeshes m = pose_meshes(Var{}, in[1], in[0], *st);
                 return concat({reshape(m.posed, {2, 120}), reshape(m.bones, {2, 120})}, 1);
               }});
  // The leg-swap hypotheses (leg_swap.h): frame 0 swaps the front pair, frame 1 the hind pair, so
  // both the permuted and the kept rows carry gradient; then posed as above.
  Tensor choice(Shape{2, 2});
  choice[0] = 1, choice[3] = 1;
  r.push_back({"shape/posing/leg_swap", {case_randn("shape/posing/leg_swap", 0, Shape{2, 20, 3}, 0.5),
                                         case_randn("shape/posing/leg_swap", 1, Shape{2, 40, 3})},
               {},
               [st, choice](Tape& t, std::span<const Var> in) {
                 const PosedMeshes m = pose_meshes(Var{}, in[1], swap_leg_pairs(in[0], choice), *st);
                 return concat({reshape(m.posed, {2, 120}), reshape(m.angles, {2, 60})}, 1);
               }});
}

// shape_forward end to end at an iteration with articulation on and deformation off (so that the
// heuristic skeleton, which has no gradient, does not move under the finite differences): w.r.t.
// feat_key, tokens and every parameter of the model.
void add_shape_forward_case(GradcheckRegistry& r) {
  auto store = std::make_shared<ParamStore>();
  Rng rng(41);
  ShapeModelOptions o;
  o.sdf = tiny_sdf(true);
  o.deform = tiny_deform(DeformAveraging::kOutput);
  o.deform.feat_dim = 4;
  o.articulation = tiny_articulation();
  o.schedule = ShapeSchedule{5, 5, 100, 0, 16, 16};
  auto model = std::make_shared<ShapeModel>(*store, o, rng);
  const Tensor base = quadruped_points();
  const Tensor w2c = test_w2c(2);
  add_module_case(r, "shape/shape_forward", store, randn_inputs({Shape{2, 4}, Shape{2, 3, 3, 5}}), {},
                  [model, base, w2c](const ParamVars& pv, std::span<const Var> d) {
                    Tape& t = pv.tape();
                    BaseMesh mesh;
                    mesh.vertices = t.constant(base);
                    EncoderOutput enc;
                    enc.feat_key = d[0];
                    enc.tokens = d[1];
                    const PosedMeshes m = shape_forward(pv, *model, mesh, enc, t.constant(w2c), Perspective{}, 1, 2, 10);
                    return concat({reshape(m.posed, {2, 120}), reshape(m.angles, {2, 60})}, 1);
                  });
}

}  // namespace

void add_shape_cases(GradcheckRegistry& r) {
  add_base_shape_cases(r);
  add_deformation_cases(r);
  add_articulation_cases(r);
  add_posing_cases(r);
  add_shape_forward_case(r);
}

PONY_NS_END
