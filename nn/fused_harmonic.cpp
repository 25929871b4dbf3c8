// fused_harmonic.cpp: the fused harmonic embedding; see fused_harmonic.h.
// Shapes: x viewed as [R, C], output [R, W] with W = C*include + 2*C*F; rows run in parallel.
#include "nn/fused_harmonic.h"

#include <algorithm>
#include <cmath>

#include "autodiff/thread_pool.h"

PONY_NS_BEGIN

namespace {

constexpr int64_t kGrain = 1 << 13;  // output elements per thread chunk
constexpr int kMaxFreqs = 32;

// The frequencies are recomputed in backward from (base, F): the attrs block is 48 bytes.
struct HarmonicAttrs {
  int64_t R, C;
  real base;
  int32_t F;
  bool include;
};

inline void frequencies(real base, int F, real* w) {
  for (int k = 0; k < F; ++k) w[k] = base * real(std::ldexp(1.0, k));
}

void harmonic_backward(Tape& t, const Node& n) {
  real* gx = t.input_grad(n, 0);
  if (!gx) return;
  const HarmonicAttrs at = Tape::attrs<HarmonicAttrs>(n);
  const int64_t R = at.R, C = at.C, F = at.F;
  const int64_t raw = at.include ? C : 0, W = raw + 2 * C * F;
  real w[kMaxFreqs];
  frequencies(at.base, at.F, w);
  const real* Y = n.value;
  const real* G = n.grad;
  const int64_t grain = std::max<int64_t>(1, kGrain / std::max<int64_t>(W, 1));
  ThreadPool::global().parallel_for(0, R, grain, [&](int64_t r0, int64_t r1) {
    for (int64_t r = r0; r < r1; ++r) {
      const real* y = Y + r * W;
      const real* g = G + r * W;
      real* dx = gx + r * C;
      const real* ys = y + raw;
      const real* yc = ys + C * F;
      const real* gs = g + raw;
      const real* gc = gs + C * F;
      for (int64_t c = 0; c < C; ++c) {
        real s = at.include ? g[c] : real(0);
        for (int64_t k = 0; k < F; ++k) {
          const int64_t i = c * F + k;
          s += w[k] * (gs[i] * yc[i] - gc[i] * ys[i]);
        }
        dx[c] += s;
      }
    }
  });
}

}  // namespace

Var harmonic_embedding(Var x, int freqs, real base, bool include_input) {
  PONY_CHECK(x.valid() && x.ndim() >= 1, "harmonic_embedding: x must have a feature dim, got ",
             x.valid() ? x.shape().str() : std::string("an empty Var"));
  PONY_CHECK(freqs >= 0 && freqs <= kMaxFreqs, "harmonic_embedding: ", freqs, " frequencies, expected 0..",
             kMaxFreqs, " (x ", x.shape().str(), ")");
  const Shape xs = x.shape();
  const int64_t C = xs[-1], R = C ? x.numel() / C : 0, F = freqs;
  const int64_t raw = include_input ? C : 0, W = raw + 2 * C * F;
  PONY_CHECK(W >= 1, "harmonic_embedding: empty output for x ", xs.str(), " with ", freqs,
             " frequencies and no raw input");
  Shape ys = xs;
  ys.dims[ys.ndim - 1] = static_cast<int32_t>(W);
  Tape& t = *x.tape;
  Var y = t.record("harmonic_embedding", ys, {x}, &harmonic_backward);
  t.attrs<HarmonicAttrs>(y) = {R, C, base, freqs, include_input};
  real w[kMaxFreqs];
  frequencies(base, freqs, w);
  const real* X = x.data();
  real* Y = y.data();
  const int64_t grain = std::max<int64_t>(1, kGrain / std::max<int64_t>(W, 1));
  ThreadPool::global().parallel_for(0, R, grain, [&](int64_t r0, int64_t r1) {
    for (int64_t r = r0; r < r1; ++r) {
      const real* xr = X + r * C;
      real* yr = Y + r * W;
      real* ysin = yr + raw;
      real* ycos = ysin + C * F;
      for (int64_t c = 0; c < C; ++c) {
        if (include_input) yr[c] = xr[c];
        for (int64_t k = 0; k < F; ++k) {
          const real a = xr[c] * w[k];
          ysin[c * F + k] = std::sin(a);
          ycos[c * F + k] = std::cos(a);
        }
      }
    }
  });
  return y;
}

PONY_NS_END
