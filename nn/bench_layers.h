// bench_layers.h: the body of the `transformer_fwd_bwd` benchmark, for `pony bench` to time.
//
// Workload (the same as ../shared/peers/torch_peer.py): a 4-layer post-LN TransformerEncoder,
// d_model 256, 4 heads, dim_feedforward 1024, dropout 0, PyTorch's default activation (ReLU),
// batch_first input [8, 10, 256] (no gradient), loss mean(out^2); one step = clear the tape,
// forward, backward. Parameters live in a ParamStore, bound each step with ParamGrad::kOverwrite:
// backward writes their gradients whole, so no zero fill (the peer's zero_grad(set_to_none=True)).
#pragma once
#include <memory>
#include <vector>

#include "autodiff/tape.h"
#include "nn/transformer.h"

PONY_NS_BEGIN

struct TransformerBenchConfig {
  int layers = 4;
  int64_t d_model = 256, heads = 4, dim_feedforward = 1024, batch = 8, seq = 10;
  Activation activation = Activation::kRelu;
};

class TransformerFwdBwd {
 public:
  explicit TransformerFwdBwd(const TransformerBenchConfig& c = {});
  TransformerFwdBwd(const TransformerFwdBwd&) = delete;
  TransformerFwdBwd& operator=(const TransformerFwdBwd&) = delete;
  real step();  // returns the loss
  ParamStore& store() { return store_; }

 private:
  TransformerBenchConfig c_;
  ParamStore store_;
  std::vector<TransformerEncoderLayer> layers_;
  Tensor x_;
  Tape tape_;
};

// Median milliseconds of one step over at least `min_seconds` of timed steps (and 10 steps),
// after a short warm-up.
double transformer_fwd_bwd_ms(double min_seconds = 0.5, const TransformerBenchConfig& c = {});

PONY_NS_END
