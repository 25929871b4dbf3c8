// vae_cases.cpp: finite-difference checks of the motion VAE (motion_vae.h) at tiny sizes: d 8, one
// layer per stack, 2 heads, T 3, a 6-d bone input. Every parameter of the store is a checked input
// (a perturbed copy, so that zero biases and unit norms are not special points). The VAE has no
// kinks (GELU, LayerNorm, softmax, tanh), so inputs need no nudging. eps and z are fixed tensors.
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "autodiff/cases/cases.h"
#include "autodiff/ops.h"
#include "core/model/cases/model_cases.h"
#include "core/model/motion_vae.h"

PONY_NS_BEGIN

namespace {

MotionVaeOptions tiny_vae(bool extra_constraints) {
  MotionVaeOptions o;
  o.dim = 8;
  o.layers = 1;
  o.heads = 2;
  o.ff_dim = 16;
  o.input_dim = 6;
  o.constraints.extra_constraints = extra_constraints;
  return o;
}

struct VaeCase {
  std::shared_ptr<ParamStore> store = std::make_shared<ParamStore>();
  std::shared_ptr<MotionVAE> vae;
};

VaeCase make_vae(bool extra_constraints, uint64_t seed) {
  VaeCase c;
  Rng rng(seed);
  c.vae = std::make_shared<MotionVAE>(c.store->scope("vae"), tiny_vae(extra_constraints), rng);
  c.store->finalize();
  return c;
}

// `data` (checked) followed by every parameter of the store, perturbed by 0.2 N(0, 1) (checked
// when check_params).
void add_vae_case(GradcheckRegistry& r, const std::string& name, const VaeCase& c, std::vector<Tensor> data,
                  std::function<Var(const ParamVars&, std::span<const Var>)> f, bool check_params = true) {
  const size_t nd = data.size();
  std::vector<bool> diff(nd, true);
  diff.resize(nd + c.store->size(), check_params);
  int k = 1000;
  for (const Param& p : *c.store) {
    Tensor v = p.value_tensor();
    const Tensor n = case_randn(name, k++, p.shape(), 0.2);
    for (int64_t i = 0; i < v.numel(); ++i) v[i] += n[i];
    data.push_back(std::move(v));
  }
  std::shared_ptr<ParamStore> store = c.store;
  r.push_back({name, std::move(data), std::move(diff), [store, f, nd](Tape& t, std::span<const Var> in) {
                 const ParamVars pv(t, *store, in.subspan(nd));
                 return f(pv, in.first(nd));
               }});
}

}  // namespace

void add_vae_cases(GradcheckRegistry& r) {
  const int64_t B = 2, T = 3, J = 20;
  // The extra-constraints variant only changes the constant scale after tanh: its weights add
  // nothing the first case does not check, so only the inputs are checked there.
  for (bool extra : {false, true}) {
    const std::string name = std::string("vae/encode_decode") + (extra ? "/extra_constraints" : "");
    const VaeCase c = make_vae(extra, 51);
    const Tensor eps = case_randn(name, 900, Shape{B, 8});
    std::shared_ptr<MotionVAE> vae = c.vae;
    add_vae_case(r, name, c, {case_randn(name, 0, Shape{B, T, J, 6})},
                 [vae, eps](const ParamVars& pv, std::span<const Var> d) {
                   const VaeOutput o = encode_decode(pv, *vae, d[0], eps);
                   return concat({reshape(o.angles, {B, T * J * 3}), o.mu, o.logvar}, 1);
                 },
                 !extra);
  }
  {
    const std::string name = "vae/sample";
    const VaeCase c = make_vae(false, 52);
    Tensor z = case_randn(name, 900, Shape{B, 8}, 1.5);
    std::shared_ptr<MotionVAE> vae = c.vae;
    add_vae_case(r, name, c, {}, [vae, z](const ParamVars& pv, std::span<const Var>) {
      return vae->decode(pv, pv.tape().constant(z), T);
    });
  }
  {
    const std::string name = "vae/stage2_loss";
    const VaeCase c = make_vae(false, 53);
    const Tensor eps = case_randn(name, 900, Shape{1, 8});
    const Tensor teacher = case_randn(name, 901, Shape{1, T, J, 3}, 0.3);
    std::shared_ptr<MotionVAE> vae = c.vae;
    add_vae_case(r, name, c, {case_randn(name, 0, Shape{1, T, J, 6})},
                 [vae, eps, teacher](const ParamVars& pv, std::span<const Var> d) {
                   return vae_stage2_loss(encode_decode(pv, *vae, d[0], eps), teacher, config::LossWeights{}).total;
                 });
  }
}

PONY_NS_END
