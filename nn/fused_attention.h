// fused_attention.h: multi-head scaled-dot-product attention, softmax(Q K^T * scale) V, as ONE
// tape node with a hand-written backward.
//
// Layout (no copies, no permutes): q, k and v are token matrices [B, L, C] (batch_first) or
// [L, B, C] (sequence first, PyTorch's default), and head h of q reads the columns
// q_offset + h*head_dim .. + head_dim of each token row; likewise k and v. So the packed output of
// an in-projection [.., 3E] is passed as q, k and v with offsets 0, E and 2E. The output is
// [B, Lq, E] or [Lq, B, E] with the heads concatenated (column h*head_dim + e), E = heads*head_dim:
// exactly what PyTorch's MultiheadAttention feeds its out_proj.
//
// Masks: key_padding_mask [B, Lk] (nonzero = padded key, ignored, PyTorch's True) and a causal
// flag (query i sees keys j <= i, torch's is_causal). A query row whose keys are all masked is an
// error (PyTorch would return NaN there). Dropout on the attention probabilities (p > 0) draws
// its mask from the given Rng, in (b, h, i, j) order, before any parallel work.
//
// The forward keeps the probabilities P [B, H, Lq, Lk] (and the dropout mask) in the tape's
// arena; the backward is dP = dO V^T, dS = P * (dP - rowsum(dP * P)), dQ = scale dS K,
// dK = scale dS^T Q, dV = P^T dO. Short sequences run as vectorised loops, long ones (Lq*Lk >=
// 1024) as GEMMs; groups of (batch, head) pairs are claimed by the threads (fused_parallel.h),
// each pair owning its own rows and columns of the gradients, so the sums are race-free and
// deterministic. The softmax uses fused_math.h's exp in float.
#pragma once
#include "autodiff/tape.h"

PONY_NS_BEGIN

class Rng;

struct AttentionOptions {
  int64_t heads = 1;
  int64_t embed_dim = 0;  // E = heads * head_dim; 0: q's last dim minus q_offset
  bool batch_first = true;
  int64_t q_offset = 0, k_offset = 0, v_offset = 0;
  Var key_padding_mask;   // [B, Lk] or empty
  bool causal = false;
  real scale = 0;         // 0: 1 / sqrt(head_dim)
  real dropout_p = 0;     // on the probabilities; needs rng when > 0
  Rng* rng = nullptr;
};

Var scaled_dot_product_attention(Var q, Var k, Var v, const AttentionOptions& o);

PONY_NS_END
