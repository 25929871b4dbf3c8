// golden_optim_test.cpp: 10 steps of our Adam / AdamW on the reference MLP with a fixed loss,
// mean((mlp(x) - y)^2), against torch.optim.Adam / AdamW (single-tensor path): the loss of every
// step and the parameters after the last (golden.h: metric; kOptimTol for the parameters).
#include <gtest/gtest.h>

#include <memory>
#include <string>

#include "autodiff/ops.h"
#include "golden.h"
#include "nn/mlp.h"
#include "nn/optim.h"

namespace pony::golden {
namespace {

void run_adam(const std::string& name) {
  Fixture f(name);
  const auto& c = f.config();
  LoadedModule<MLP> net(f, [](const nlohmann::json& cfg, ParamScope s, Rng& rng) { return MLP(s, mlp_options(cfg), rng); });
  ParamStore& s = net.store;
  const MLP& mlp = net.module;
  std::unique_ptr<Adam> opt;
  if (c["optimizer"] == "adam") {
    AdamOptions a;
    a.lr = c["lr"], a.beta1 = c["beta1"], a.beta2 = c["beta2"], a.eps = c["eps"], a.weight_decay = c["weight_decay"];
    opt = std::make_unique<Adam>(s, a);
  } else {
    AdamWOptions a;
    a.lr = c["lr"], a.beta1 = c["beta1"], a.beta2 = c["beta2"], a.eps = c["eps"], a.weight_decay = c["weight_decay"];
    opt = std::make_unique<AdamW>(s, a);
  }
  const int steps = c["steps"];
  const Tensor x = f["in.x"], y = f["in.y"];
  Tensor losses(Shape{steps});
  Tape t;
  for (int k = 0; k < steps; ++k) {
    t.clear();
    opt->zero_grad();
    const Var d = sub(mlp.forward(t, t.constant(x)), t.constant(y));
    const Var loss = mean(mul(d, d));
    losses[k] = loss.item();
    t.backward(loss);
    opt->step();
  }
  f.check(losses, "loss", kForwardTol);
  for (const Param& p : s) f.check(p.value_tensor(), "step10.param." + p.name(), kOptimTol);
}

TEST(GoldenOptim, Adam) { run_adam("adam_mlp"); }
TEST(GoldenOptim, AdamWithL2) { run_adam("adam_l2_mlp"); }
TEST(GoldenOptim, AdamW) { run_adam("adamw_mlp"); }

}  // namespace
}  // namespace pony::golden
