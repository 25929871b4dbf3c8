// bench_layers.cpp: the transformer_fwd_bwd benchmark body; see bench_layers.h.
#include "nn/bench_layers.h"

#include <algorithm>
#include <chrono>
#include <string>

#include "autodiff/ops.h"

PONY_NS_BEGIN

TransformerFwdBwd::TransformerFwdBwd(const TransformerBenchConfig& c) : c_(c), tape_(size_t(1) << 24) {
  Rng rng(7);
  TransformerLayerOptions o;
  o.d_model = c.d_model;
  o.heads = c.heads;
  o.dim_feedforward = c.dim_feedforward;
  o.dropout = 0;
  o.activation = c.activation;
  o.batch_first = true;
  ParamScope s = store_.scope("layers");
  for (int l = 0; l < c.layers; ++l) layers_.emplace_back(s.scope(std::to_string(l)), o, rng);
  store_.finalize();
  x_ = Tensor::randn(Shape{c.batch, c.seq, c.d_model}, rng);
  tape_.set_param_grad(ParamGrad::kOverwrite);
}

real TransformerFwdBwd::step() {
  tape_.clear();  // no zero_grad: the parameters are bound with ParamGrad::kOverwrite
  Var h = tape_.constant(x_);
  for (const auto& layer : layers_) h = layer.forward(tape_, h);
  const Var loss = mean(square(h));
  tape_.backward(loss);
  return loss.item();
}

double transformer_fwd_bwd_ms(double min_seconds, const TransformerBenchConfig& c) {
  using clock = std::chrono::steady_clock;
  TransformerFwdBwd b(c);
  for (int i = 0; i < 5; ++i) b.step();
  std::vector<double> ts;
  double total = 0;
  while (ts.size() < 10 || total < min_seconds) {
    const auto t0 = clock::now();
    b.step();
    const double dt = std::chrono::duration<double, std::milli>(clock::now() - t0).count();
    ts.push_back(dt);
    total += dt * 1e-3;
  }
  std::sort(ts.begin(), ts.end());
  const size_t n = ts.size();
  return n % 2 ? ts[n / 2] : 0.5 * (ts[n / 2 - 1] + ts[n / 2]);
}

PONY_NS_END
