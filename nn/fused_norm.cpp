// fused_norm.cpp: the fused residual add + LayerNorm node; see fused_norm.h.
// Shapes: rows R = numel / C of length C; the sum s = x + residual is saved as [R, C].
#include "nn/fused_norm.h"

#include <algorithm>
#include <cmath>

#include "autodiff/thread_pool.h"
#include "nn/fused_parallel.h"

PONY_NS_BEGIN

namespace {

constexpr int64_t kSplitElems = 4096;  // below this, one thread

struct AddNormAttrs {
  real* s;     // x + residual [R, C] (x itself when there is no residual)
  real* mean;  // [R]
  real* rstd;  // [R]
  int64_t R, C;
  int8_t has_r, has_w, has_b;
};

// Units of rows (or of columns for the weight gradients), claimed dynamically.
int64_t units_for(int64_t n) { return n < kSplitElems ? 1 : 2 * ThreadPool::global().size(); }

inline void part_range(int64_t n, int64_t parts, int64_t p, int64_t& b, int64_t& e) {
  b = n * p / parts;
  e = n * (p + 1) / parts;
}

void add_norm_backward(Tape& t, const Node& n) {
  const AddNormAttrs at = Tape::attrs<AddNormAttrs>(n);
  const int64_t R = at.R, C = at.C;
  int k = 1;
  real* gx = t.input_grad(n, 0);
  real* gr = at.has_r ? t.input_grad(n, k++) : nullptr;
  const int wi = at.has_w ? k++ : -1;
  const int bi = at.has_b ? k++ : -1;
  real* gw = wi >= 0 ? t.input_grad(n, wi) : nullptr;
  real* gb = bi >= 0 ? t.input_grad(n, bi) : nullptr;
  const real* w = wi >= 0 ? t.input(n, wi).value : nullptr;
  const real* dy = n.grad;
  const real* S = at.s;
  const int64_t parts = units_for(R * C);
  run_units(parts, [&](int64_t p) {
    if (gx || gr) {
      int64_t r0, r1;
      part_range(R, parts, p, r0, r1);
      for (int64_t r = r0; r < r1; ++r) {
        const real* s = S + r * C;
        const real* g = dy + r * C;
        const real mu = at.mean[r], rs = at.rstd[r];
        real sg = 0, sgx = 0;
        for (int64_t c = 0; c < C; ++c) {
          const real gc = w ? g[c] * w[c] : g[c];
          sg += gc;
          sgx += gc * (s[c] - mu) * rs;
        }
        const real mg = sg / real(C), mgx = sgx / real(C);
        for (int64_t c = 0; c < C; ++c) {
          const real gc = w ? g[c] * w[c] : g[c];
          const real d = rs * (gc - mg - (s[c] - mu) * rs * mgx);
          if (gx) gx[r * C + c] += d;
          if (gr) gr[r * C + c] += d;
        }
      }
    }
    if (gw || gb) {
      int64_t c0, c1;
      part_range(C, parts, p, c0, c1);
      for (int64_t r = 0; r < R; ++r) {
        const real* s = S + r * C;
        const real* g = dy + r * C;
        const real mu = at.mean[r], rs = at.rstd[r];
        for (int64_t c = c0; c < c1; ++c) {
          if (gw) gw[c] += g[c] * (s[c] - mu) * rs;
          if (gb) gb[c] += g[c];
        }
      }
    }
  });
}

}  // namespace

Var add_layer_norm(Var x, Var residual, Var weight, Var bias, real eps) {
  PONY_CHECK(x.valid() && x.ndim() >= 1, "add_layer_norm: x must have a feature dim");
  const Shape xs = x.shape();
  const int64_t C = xs[-1];
  PONY_CHECK(C >= 1, "add_layer_norm: empty feature dim in x ", xs.str());
  PONY_CHECK(eps > 0, "add_layer_norm: eps ", eps, " must be positive");
  if (residual.valid())
    PONY_CHECK(residual.tape == x.tape && residual.shape() == xs, "add_layer_norm: residual ", residual.shape().str(),
               " vs x ", xs.str(), " (must match)");
  for (const Var* p : {&weight, &bias})
    if (p->valid())
      PONY_CHECK(p->tape == x.tape && p->ndim() == 1 && p->shape()[0] == C, "add_layer_norm: ",
                 p == &weight ? "weight " : "bias ", p->shape().str(), " vs x ", xs.str(), ", expected [", C, "]");
  const int64_t R = x.numel() / C;
  Var ins[4];
  int k = 0;
  ins[k++] = x;
  if (residual.valid()) ins[k++] = residual;
  if (weight.valid()) ins[k++] = weight;
  if (bias.valid()) ins[k++] = bias;
  Tape& t = *x.tape;
  Var y = t.record("add_layer_norm", xs, std::span<const Var>(ins, static_cast<size_t>(k)), &add_norm_backward);
  const bool saving = y.requires_grad();
  // Without a residual the sum is x itself; with one, it lives in the arena (or, when nothing is
  // saved, in the output buffer, which is overwritten row by row after use).
  real* S = residual.valid() ? (saving ? t.alloc(R * C) : y.data()) : x.data();
  real* mean = saving ? t.alloc(R) : nullptr;
  real* rstd = saving ? t.alloc(R) : nullptr;
  t.attrs<AddNormAttrs>(y) = {S, mean, rstd, R, C, residual.valid(), weight.valid(), bias.valid()};
  const real* X = x.data();
  const real* Rs = residual.valid() ? residual.data() : nullptr;
  const real* w = weight.valid() ? weight.data() : nullptr;
  const real* b = bias.valid() ? bias.data() : nullptr;
  real* Y = y.data();
  const int64_t parts = units_for(R * C);
  run_units(parts, [&](int64_t p) {
    int64_t r0, r1;
    part_range(R, parts, p, r0, r1);
    for (int64_t r = r0; r < r1; ++r) {
      real* s = S + r * C;
      if (Rs)
        for (int64_t c = 0; c < C; ++c) s[c] = X[r * C + c] + Rs[r * C + c];
      // Two passes: the centred sum of squares does not cancel like E[x^2] - E[x]^2.
      real sum = 0;
      for (int64_t c = 0; c < C; ++c) sum += s[c];
      const real mu = sum / real(C);
      real ss = 0;
      for (int64_t c = 0; c < C; ++c) ss += (s[c] - mu) * (s[c] - mu);
      const real rs = real(1) / std::sqrt(ss / real(C) + eps);
      if (mean) mean[r] = mu, rstd[r] = rs;
      real* yr = Y + r * C;
      for (int64_t c = 0; c < C; ++c) {
        const real v = (s[c] - mu) * rs;
        yr[c] = (w ? v * w[c] : v) + (b ? b[c] : real(0));
      }
    }
  });
  return y;
}

PONY_NS_END
