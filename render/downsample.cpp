// downsample.cpp: nearest downsample / upsample and average pool (see downsample.h). All three
// loop over coarse rows (n, y); each coarse row owns its s fine rows, so rows split across
// threads write disjoint memory in both directions.
#include "render/downsample.h"

#include <algorithm>
#include <cstring>

#include "autodiff/thread_pool.h"

PONY_NS_BEGIN

namespace {

struct ResampleAttrs {
  int32_t N, H, W, C, s;  // coarse sizes
};

enum class Kind { kDown, kUp, kPool };

// Coarse [N,H,W,C] and fine [N,Hs,Ws,C] shapes of the op's input (rank 3 or 4 kept).
void shapes_of(const char* op, const Shape& in, int s, bool in_is_fine, ResampleAttrs& a, Shape& out) {
  PONY_CHECK(in.ndim == 3 || in.ndim == 4, op, ": input must be [N,H,W,C] or [N,H,W], got ", in.str());
  PONY_CHECK(s >= 1 && s <= 64, op, ": factor ", s, " out of range 1..64");
  const int64_t C = in.ndim == 4 ? in[3] : 1;
  int64_t H = in[1], W = in[2];
  if (in_is_fine) {
    PONY_CHECK(H % s == 0 && W % s == 0, op, ": input ", in.str(), " has H, W not divisible by the factor ", s);
    H /= s;
    W /= s;
  }
  a = {int32_t(in[0]), int32_t(H), int32_t(W), int32_t(C), int32_t(s)};
  const int64_t oh = in_is_fine ? H : H * s, ow = in_is_fine ? W : W * s;
  out = in.ndim == 4 ? Shape{in[0], oh, ow, C} : Shape{in[0], oh, ow};
}

// For each coarse pixel block: fn(coarse row pointer offset, fine offsets) via explicit loops.
template <class Body>
void for_coarse_rows(const ResampleAttrs& a, Body&& body) {
  const int64_t rows = int64_t(a.N) * a.H;
  const int64_t grain = std::max<int64_t>(1, 16384 / std::max<int64_t>(1, int64_t(a.W) * a.C * a.s * a.s));
  ThreadPool::global().parallel_for(0, rows, grain, [&](int64_t b, int64_t e) {
    for (int64_t r = b; r < e; ++r) body(r / a.H, r % a.H);
  });
}

// Offsets (in reals) of coarse pixel (n, y, x) and fine pixel (n, y s + i, x s + j).
inline int64_t coarse_at(const ResampleAttrs& a, int64_t n, int64_t y, int64_t x) {
  return ((n * a.H + y) * a.W + x) * a.C;
}
inline int64_t fine_at(const ResampleAttrs& a, int64_t n, int64_t y, int64_t x) {
  return ((n * a.H * a.s + y) * a.W * a.s + x) * a.C;
}

template <Kind K>
void resample_backward(Tape& t, const Node& nd) {
  real* gi = t.input_grad(nd, 0);
  if (!gi) return;
  const ResampleAttrs a = Tape::attrs<ResampleAttrs>(nd);
  const real* g = nd.grad;
  const int s = a.s, C = a.C;
  const real inv = real(1) / real(s * s);
  for_coarse_rows(a, [&](int64_t n, int64_t y) {
    for (int64_t x = 0; x < a.W; ++x) {
      const int64_t co = coarse_at(a, n, y, x);
      if constexpr (K == Kind::kDown) {
        real* d = gi + fine_at(a, n, y * s, x * s);
        for (int c = 0; c < C; ++c) d[c] += g[co + c];
      } else if constexpr (K == Kind::kUp) {
        real* d = gi + co;
        for (int i = 0; i < s; ++i)
          for (int j = 0; j < s; ++j) {
            const real* src = g + fine_at(a, n, y * s + i, x * s + j);
            for (int c = 0; c < C; ++c) d[c] += src[c];
          }
      } else {
        for (int i = 0; i < s; ++i)
          for (int j = 0; j < s; ++j) {
            real* d = gi + fine_at(a, n, y * s + i, x * s + j);
            for (int c = 0; c < C; ++c) d[c] += g[co + c] * inv;
          }
      }
    }
  });
}

template <Kind K>
Var resample(const char* op, Var in, int s) {
  PONY_CHECK(in.valid(), op, ": empty input variable");
  ResampleAttrs a;
  Shape os;
  shapes_of(op, in.shape(), s, K != Kind::kUp, a, os);
  Tape& t = *in.tape;
  Var out = t.record(op, os, {in}, &resample_backward<K>);
  const real* x = in.data();
  real* o = out.data();
  const int C = a.C;
  const real inv = real(1) / real(s * s);
  for_coarse_rows(a, [&](int64_t n, int64_t y) {
    for (int64_t xx = 0; xx < a.W; ++xx) {
      const int64_t co = coarse_at(a, n, y, xx);
      if constexpr (K == Kind::kDown) {
        std::memcpy(o + co, x + fine_at(a, n, y * s, xx * s), sizeof(real) * size_t(C));
      } else if constexpr (K == Kind::kUp) {
        for (int i = 0; i < s; ++i)
          for (int j = 0; j < s; ++j) std::memcpy(o + fine_at(a, n, y * s + i, xx * s + j), x + co, sizeof(real) * size_t(C));
      } else {
        for (int c = 0; c < C; ++c) {
          real sum = 0;
          for (int i = 0; i < s; ++i)
            for (int j = 0; j < s; ++j) sum += x[fine_at(a, n, y * s + i, xx * s + j) + c];
          o[co + c] = sum * inv;
        }
      }
    }
  });
  t.attrs<ResampleAttrs>(out) = a;
  return out;
}

}  // namespace

Var downsample_nearest(Var fine, int factor) { return resample<Kind::kDown>("downsample_nearest", fine, factor); }
Var upsample_nearest(Var coarse, int factor) { return resample<Kind::kUp>("upsample_nearest", coarse, factor); }
Var avg_pool(Var fine, int factor) { return resample<Kind::kPool>("avg_pool", fine, factor); }

PONY_NS_END
