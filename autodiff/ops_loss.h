// ops_loss.h: losses with PyTorch's semantics. reduction: mean (default), sum, or none.
#pragma once
#include "autodiff/tape.h"

PONY_NS_BEGIN

enum class Reduction { kMean, kSum, kNone };

Var l1_loss(Var pred, Var target, Reduction r = Reduction::kMean);
Var mse_loss(Var pred, Var target, Reduction r = Reduction::kMean);
// Binary cross-entropy on probabilities p in (0, 1), log clamped at -100 like PyTorch.
// weight (optional, broadcast to pred's shape) multiplies each element's loss.
Var bce_loss(Var p, Var target, Reduction r = Reduction::kMean);
Var bce_loss(Var p, Var target, Var weight, Reduction r = Reduction::kMean);
// BCE on logits (stable): max(x,0) - x*t + log(1 + exp(-|x|)).
Var bce_with_logits_loss(Var logits, Var target, Reduction r = Reduction::kMean);

PONY_NS_END
