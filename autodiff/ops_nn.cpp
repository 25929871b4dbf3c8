// ops_nn.cpp: layer_norm, group_norm, conv2d and bilinear grid_sample with their backward.
//
// Shapes follow PyTorch: layer_norm normalises the last dim of x [..., C]; group_norm takes
// x [N, C, *spatial] and normalises each of `groups` contiguous blocks of C/groups channels per
// sample; conv2d is x [N, Cin, H, W] * w [Cout, Cin, kh, kw] -> [N, Cout, Ho, Wo]; grid_sample maps
// x [N, C, H, W] and grid [N, Ho, Wo, 2] to [N, C, Ho, Wo]. Optional weight/bias are empty Vars and
// are then not recorded as inputs; the attrs say which inputs are present.
//
// Scatter-type accumulations (weight/bias gradients, col2im, grid_sample's input gradient) are
// parallelised over the destination, each destination summed in a fixed order, so results are
// bit-identical run to run.
#include "autodiff/ops_nn.h"

#include <algorithm>
#include <cmath>
#include <utility>
#include <vector>

#include "autodiff/gemm.h"
#include "autodiff/thread_pool.h"

PONY_NS_BEGIN

namespace {

constexpr int64_t kGrain = 1 << 14;  // elements of work per thread chunk; smaller ops run inline

// Items per chunk so that one chunk does about kGrain elements of work.
int64_t grain_for(int64_t work_per_item) { return std::max<int64_t>(1, kGrain / std::max<int64_t>(1, work_per_item)); }

template <class F>
void parallel(int64_t n, int64_t work_per_item, F&& f) {
  ThreadPool::global().parallel_for(0, n, grain_for(work_per_item), std::forward<F>(f));
}

// Temporaries that backward does not need: reused per thread, so a warm step allocates nothing and
// the arena only holds what is saved.
real* scratch(int slot, int64_t n) {
  thread_local std::vector<real> bufs[3];
  auto& b = bufs[slot];
  if (static_cast<int64_t>(b.size()) < n) b.resize(static_cast<size_t>(n));
  return b.data();
}

void check_param(const char* op, Var x, Var p, const char* what, int64_t c) {
  if (!p.valid()) return;
  PONY_CHECK(p.tape == x.tape, op, ": ", what, " on another tape");
  PONY_CHECK(p.ndim() == 1 && p.shape()[0] == c, op, ": ", what, " ", p.shape().str(), " vs input ",
             x.shape().str(), ", expected [", c, "]");
}

// Inputs [x, weight?, bias?] in this order; the attrs record which are present.
int collect_inputs(Var x, Var w, Var b, Var* ins) {
  int k = 0;
  ins[k++] = x;
  if (w.valid()) ins[k++] = w;
  if (b.valid()) ins[k++] = b;
  return k;
}

// ---- shared normalisation kernels ----
// A "row" is one normalisation group of `len` contiguous elements: all of the last dim for
// layer_norm, C/groups channels times the spatial size for group_norm. Inside a row the channel
// changes every `inner` elements (inner = 1 for layer_norm, the spatial size for group_norm), and
// row r starts at channel (r % groups) * (len / inner).

struct NormAttrs {
  real* mean;
  real* rstd;
  int64_t len, inner, C;
  int32_t groups;  // 1 for layer_norm
  int8_t has_w, has_b;
};

inline int64_t channel_base(int64_t r, int64_t len, int64_t inner, int32_t groups) {
  return (r % groups) * (len / inner);
}

void norm_forward(const real* x, real* y, real* mean, real* rstd, const real* w, const real* b, int64_t rows,
                  int64_t len, int64_t inner, int32_t groups, real eps) {
  parallel(rows, len, [&](int64_t r0, int64_t r1) {
    for (int64_t r = r0; r < r1; ++r) {
      const real* xr = x + r * len;
      real* yr = y + r * len;
      // Two passes: the centred sum of squares does not cancel like E[x^2] - E[x]^2.
      real s = 0;
      for (int64_t i = 0; i < len; ++i) s += xr[i];
      const real mu = s / real(len);
      real ss = 0;
      for (int64_t i = 0; i < len; ++i) {
        const real d = xr[i] - mu;
        ss += d * d;
      }
      const real rs = real(1) / std::sqrt(ss / real(len) + eps);
      mean[r] = mu;
      rstd[r] = rs;
      const int64_t c0 = channel_base(r, len, inner, groups);
      if (!w && !b) {
        for (int64_t i = 0; i < len; ++i) yr[i] = (xr[i] - mu) * rs;
        continue;
      }
      for (int64_t cc = 0, i = 0; cc < len / inner; ++cc) {
        const real wc = w ? w[c0 + cc] : real(1);
        const real bc = b ? b[c0 + cc] : real(0);
        for (int64_t k = 0; k < inner; ++k, ++i) yr[i] = (xr[i] - mu) * rs * wc + bc;
      }
    }
  });
}

void norm_backward(Tape& t, const Node& n) {
  const NormAttrs at = Tape::attrs<NormAttrs>(n);
  const Node& nx = t.input(n, 0);
  const int wi = at.has_w ? 1 : -1;
  const int bi = at.has_b ? 1 + at.has_w : -1;
  real* gx = t.input_grad(n, 0);
  real* gw = wi >= 0 ? t.input_grad(n, wi) : nullptr;
  real* gb = bi >= 0 ? t.input_grad(n, bi) : nullptr;
  const real* w = wi >= 0 ? t.input(n, wi).value : nullptr;
  const real* x = nx.value;
  const real* dy = n.grad;
  const int64_t C = at.C, len = at.len;
  const int64_t rows = nx.numel() / len;
  const int64_t inner = at.inner;
  const int32_t groups = at.groups;

  if (gx) {
    parallel(rows, len, [&](int64_t r0, int64_t r1) {
      for (int64_t r = r0; r < r1; ++r) {
        const real* xr = x + r * len;
        const real* gr = dy + r * len;
        real* dxr = gx + r * len;
        const real mu = at.mean[r], rs = at.rstd[r];
        const int64_t c0 = channel_base(r, len, inner, groups);
        // g = dy * w; dx = rstd * (g - mean(g) - xhat * mean(g * xhat)).
        real sg = 0, sgx = 0;
        for (int64_t cc = 0, i = 0; cc < len / inner; ++cc) {
          const real wc = w ? w[c0 + cc] : real(1);
          for (int64_t k = 0; k < inner; ++k, ++i) {
            const real g = gr[i] * wc;
            sg += g;
            sgx += g * (xr[i] - mu) * rs;
          }
        }
        const real mg = sg / real(len), mgx = sgx / real(len);
        for (int64_t cc = 0, i = 0; cc < len / inner; ++cc) {
          const real wc = w ? w[c0 + cc] : real(1);
          for (int64_t k = 0; k < inner; ++k, ++i) {
            const real xh = (xr[i] - mu) * rs;
            dxr[i] += rs * (gr[i] * wc - mg - xh * mgx);
          }
        }
      }
    });
  }
  if (!gw && !gb) return;
  // Per-channel sums over rows, parallel over channels, rows in order for each channel. With one
  // group and inner == 1 (layer_norm) a row holds every channel once: walk rows contiguously.
  if (groups == 1 && inner == 1) {
    parallel(C, rows, [&](int64_t c0, int64_t c1) {
      for (int64_t r = 0; r < rows; ++r) {
        const real* xr = x + r * len;
        const real* gr = dy + r * len;
        const real mu = at.mean[r], rs = at.rstd[r];
        for (int64_t c = c0; c < c1; ++c) {
          if (gw) gw[c] += gr[c] * (xr[c] - mu) * rs;
          if (gb) gb[c] += gr[c];
        }
      }
    });
    return;
  }
  const int64_t N = rows / groups;
  const int64_t cpg = C / groups;
  parallel(C, N * inner, [&](int64_t c0, int64_t c1) {
    for (int64_t c = c0; c < c1; ++c) {
      real sw = 0, sb = 0;
      for (int64_t s = 0; s < N; ++s) {
        const int64_t r = s * groups + c / cpg;
        const int64_t off = (s * C + c) * inner;
        const real mu = at.mean[r], rs = at.rstd[r];
        for (int64_t k = 0; k < inner; ++k) {
          sw += dy[off + k] * (x[off + k] - mu) * rs;
          sb += dy[off + k];
        }
      }
      if (gw) gw[c] += sw;
      if (gb) gb[c] += sb;
    }
  });
}

// ---- conv2d ----

struct ConvGeom {
  int32_t N, Cin, H, W, Cout, kh, kw, Ho, Wo, stride, pad;
  int64_t P() const { return int64_t(Ho) * Wo; }
  int64_t K() const { return int64_t(Cin) * kh * kw; }
  bool identity_col() const { return N == 1 && kh == 1 && kw == 1 && stride == 1 && pad == 0; }
};

ConvGeom conv_geom(const Shape& xs, const Shape& ws, int32_t stride, int32_t pad) {
  ConvGeom g{};
  g.N = xs.dims[0], g.Cin = xs.dims[1], g.H = xs.dims[2], g.W = xs.dims[3];
  g.Cout = ws.dims[0], g.kh = ws.dims[2], g.kw = ws.dims[3];
  g.stride = stride, g.pad = pad;
  g.Ho = (g.H + 2 * pad - g.kh) / stride + 1;
  g.Wo = (g.W + 2 * pad - g.kw) / stride + 1;
  return g;
}

struct ConvAttrs {
  real* col;  // im2col matrix [K, N*P] saved when w needs a gradient; null otherwise
  int32_t stride, pad;
  int8_t has_b;
};

// Valid output range [lo, hi) along one axis for kernel offset j: 0 <= o*s - p + j < size.
inline void valid_range(int32_t size, int32_t out, int32_t s, int32_t p, int32_t j, int32_t& lo, int32_t& hi) {
  const int32_t a = p - j;  // need o*s >= a
  lo = a <= 0 ? 0 : (a + s - 1) / s;
  const int32_t b = size - 1 + p - j;  // need o*s <= b
  hi = b < 0 ? 0 : std::min(out, b / s + 1);
  if (lo > hi) lo = hi;
}

// col[(c*kh + i)*kw + j][n*P + oy*Wo + ox] = x[n, c, oy*s - p + i, ox*s - p + j] (0 outside).
void im2col(const ConvGeom& g, const real* x, real* col) {
  const int64_t P = g.P(), NP = int64_t(g.N) * P;
  parallel(g.K(), NP, [&](int64_t k0, int64_t k1) {
    for (int64_t k = k0; k < k1; ++k) {
      const int32_t j = int32_t(k % g.kw), i = int32_t((k / g.kw) % g.kh), c = int32_t(k / (int64_t(g.kw) * g.kh));
      int32_t xlo, xhi;
      valid_range(g.W, g.Wo, g.stride, g.pad, j, xlo, xhi);
      real* row = col + k * NP;
      for (int32_t n = 0; n < g.N; ++n) {
        const real* xc = x + (int64_t(n) * g.Cin + c) * g.H * g.W;
        for (int32_t oy = 0; oy < g.Ho; ++oy) {
          real* dst = row + n * P + int64_t(oy) * g.Wo;
          const int32_t iy = oy * g.stride - g.pad + i;
          if (iy < 0 || iy >= g.H) {
            std::fill(dst, dst + g.Wo, real(0));
            continue;
          }
          const real* src = xc + int64_t(iy) * g.W - g.pad + j;
          std::fill(dst, dst + xlo, real(0));
          for (int32_t ox = xlo; ox < xhi; ++ox) dst[ox] = src[int64_t(ox) * g.stride];
          std::fill(dst + xhi, dst + g.Wo, real(0));
        }
      }
    }
  });
}

// dx[n, c] += sum of dcol entries that im2col read from it; one task per (n, c) plane, each
// plane summed in a fixed (i, j, oy, ox) order.
void col2im(const ConvGeom& g, const real* dcol, real* dx) {
  const int64_t P = g.P(), NP = int64_t(g.N) * P;
  parallel(int64_t(g.N) * g.Cin, int64_t(g.kh) * g.kw * P, [&](int64_t t0, int64_t t1) {
    for (int64_t tk = t0; tk < t1; ++tk) {
      const int32_t n = int32_t(tk / g.Cin), c = int32_t(tk % g.Cin);
      real* dxc = dx + tk * g.H * g.W;
      for (int32_t i = 0; i < g.kh; ++i)
        for (int32_t j = 0; j < g.kw; ++j) {
          int32_t xlo, xhi;
          valid_range(g.W, g.Wo, g.stride, g.pad, j, xlo, xhi);
          const real* row = dcol + ((int64_t(c) * g.kh + i) * g.kw + j) * NP + n * P;
          for (int32_t oy = 0; oy < g.Ho; ++oy) {
            const int32_t iy = oy * g.stride - g.pad + i;
            if (iy < 0 || iy >= g.H) continue;
            const real* src = row + int64_t(oy) * g.Wo;
            real* dst = dxc + int64_t(iy) * g.W - g.pad + j;
            for (int32_t ox = xlo; ox < xhi; ++ox) dst[int64_t(ox) * g.stride] += src[ox];
          }
        }
    }
  });
}

void conv2d_backward(Tape& t, const Node& n) {
  const ConvAttrs at = Tape::attrs<ConvAttrs>(n);
  const ConvGeom g = conv_geom(t.input(n, 0).shape, t.input(n, 1).shape, at.stride, at.pad);
  real* gx = t.input_grad(n, 0);
  real* gw = t.input_grad(n, 1);
  real* gb = at.has_b ? t.input_grad(n, 2) : nullptr;
  const real* w = t.input(n, 1).value;
  const real* dy = n.grad;
  const int64_t P = g.P(), NP = int64_t(g.N) * P, K = g.K();

  // dy [N, Cout, P] as one matrix [Cout, N*P] (aliases dy when N == 1).
  const real* dyt = dy;
  if (g.N > 1) {
    real* buf = scratch(0, int64_t(g.Cout) * NP);
    parallel(int64_t(g.N) * g.Cout, P, [&](int64_t r0, int64_t r1) {
      for (int64_t r = r0; r < r1; ++r) {
        const int64_t s = r / g.Cout, co = r % g.Cout;
        std::copy(dy + r * P, dy + (r + 1) * P, buf + co * NP + s * P);
      }
    });
    dyt = buf;
  }
  if (gb) {
    parallel(g.Cout, NP, [&](int64_t c0, int64_t c1) {
      for (int64_t co = c0; co < c1; ++co) {
        real s = 0;
        for (int64_t i = 0; i < NP; ++i) s += dyt[co * NP + i];
        gb[co] += s;
      }
    });
  }
  if (gw) {
    // dW[Cout, K] += dy[Cout, NP] * col[K, NP]^T
    gemm(false, true, g.Cout, K, NP, real(1), dyt, NP, at.col, NP, real(1), gw, K);
  }
  if (gx) {
    if (g.identity_col()) {
      gemm(true, false, K, NP, g.Cout, real(1), w, K, dyt, NP, real(1), gx, NP);
    } else {
      // dcol[K, NP] = W^T * dy, then scatter back onto the input planes.
      real* dcol = scratch(1, K * NP);
      gemm(true, false, K, NP, g.Cout, real(1), w, K, dyt, NP, real(0), dcol, NP);
      col2im(g, dcol, gx);
    }
  }
}

// ---- grid_sample ----

// The four bilinear taps of one sample point; a tap outside the image has weight 0 and index 0.
struct Taps {
  int64_t idx[4];
  real wt[4];
  // d(weight)/d(ix) and d(weight)/d(iy) for each tap (0 for taps outside).
  real dwx[4], dwy[4];
};

inline void taps_of(real gx, real gy, int32_t H, int32_t W, Taps& tp) {
  const real ix = ((gx + 1) * real(W) - 1) / 2;
  const real iy = ((gy + 1) * real(H) - 1) / 2;
  const real fx = std::floor(ix), fy = std::floor(iy);
  for (int k = 0; k < 4; ++k) tp.idx[k] = 0, tp.wt[k] = 0, tp.dwx[k] = 0, tp.dwy[k] = 0;
  // Beyond one pixel outside every tap is padding (also catches NaN and huge values).
  if (!(fx >= -1 && fx <= real(W - 1) && fy >= -1 && fy <= real(H - 1))) return;
  const int32_t x0 = int32_t(fx), y0 = int32_t(fy);
  const real tx = ix - fx, ty = iy - fy;
  const real wx[2] = {1 - tx, tx}, wy[2] = {1 - ty, ty};
  const real dx[2] = {-1, 1}, dy[2] = {-1, 1};
  for (int a = 0; a < 2; ++a)
    for (int b = 0; b < 2; ++b) {
      const int32_t yy = y0 + a, xx = x0 + b;
      if (yy < 0 || yy >= H || xx < 0 || xx >= W) continue;
      const int k = a * 2 + b;
      tp.idx[k] = int64_t(yy) * W + xx;
      tp.wt[k] = wy[a] * wx[b];
      tp.dwx[k] = wy[a] * dx[b];
      tp.dwy[k] = dy[a] * wx[b];
    }
}

void grid_sample_backward(Tape& t, const Node& n) {
  const Node& nx = t.input(n, 0);
  real* gx = t.input_grad(n, 0);
  real* gg = t.input_grad(n, 1);
  const real* x = nx.value;
  const real* grid = t.input(n, 1).value;
  const real* dy = n.grad;
  const int32_t N = nx.shape.dims[0], C = nx.shape.dims[1], H = nx.shape.dims[2], W = nx.shape.dims[3];
  const int64_t P = int64_t(n.shape.dims[2]) * n.shape.dims[3], HW = int64_t(H) * W;

  if (gg) {
    parallel(int64_t(N) * P, 8 * int64_t(C), [&](int64_t p0, int64_t p1) {
      Taps tp;
      for (int64_t q = p0; q < p1; ++q) {
        const int64_t s = q / P, p = q % P;
        taps_of(grid[2 * q], grid[2 * q + 1], H, W, tp);
        real sx = 0, sy = 0;
        for (int32_t c = 0; c < C; ++c) {
          const real* xc = x + (s * C + c) * HW;
          const real g = dy[(s * C + c) * P + p];
          real vx = 0, vy = 0;
          for (int k = 0; k < 4; ++k) {
            vx += tp.dwx[k] * xc[tp.idx[k]];
            vy += tp.dwy[k] * xc[tp.idx[k]];
          }
          sx += g * vx;
          sy += g * vy;
        }
        // d ix / d gx = W / 2, d iy / d gy = H / 2.
        gg[2 * q] += sx * real(W) / 2;
        gg[2 * q + 1] += sy * real(H) / 2;
      }
    });
  }
  if (gx) {
    // Tasks own blocks of input channels of one sample, so each input element is accumulated by one
    // task in point order.
    constexpr int32_t kCb = 8;
    const int32_t nb = (C + kCb - 1) / kCb;
    parallel(int64_t(N) * nb, P * std::min(C, kCb) * 4, [&](int64_t t0, int64_t t1) {
      Taps tp;
      for (int64_t tk = t0; tk < t1; ++tk) {
        const int64_t s = tk / nb;
        const int32_t cb0 = int32_t(tk % nb) * kCb, cb1 = std::min(C, cb0 + kCb);
        for (int64_t p = 0; p < P; ++p) {
          const int64_t q = s * P + p;
          taps_of(grid[2 * q], grid[2 * q + 1], H, W, tp);
          for (int32_t c = cb0; c < cb1; ++c) {
            real* dxc = gx + (s * C + c) * HW;
            const real g = dy[(s * C + c) * P + p];
            for (int k = 0; k < 4; ++k) dxc[tp.idx[k]] += tp.wt[k] * g;
          }
        }
      }
    });
  }
}

}  // namespace

Var layer_norm(Var x, Var weight, Var bias, real eps) {
  PONY_CHECK(x.valid(), "layer_norm: empty input");
  PONY_CHECK(x.ndim() >= 1 && x.shape()[-1] > 0, "layer_norm: input ", x.shape().str(),
             " needs at least one dim with a non-zero last dim");
  PONY_CHECK(eps >= 0, "layer_norm: eps ", eps, " is negative");
  const int64_t C = x.shape()[-1];
  check_param("layer_norm", x, weight, "weight", C);
  check_param("layer_norm", x, bias, "bias", C);
  Tape& t = *x.tape;
  Var ins[3];
  const int k = collect_inputs(x, weight, bias, ins);
  const int64_t rows = x.numel() / C;
  Var out = t.record("layer_norm", x.shape(), std::span<const Var>(ins, size_t(k)), &norm_backward);
  NormAttrs at{t.alloc(rows), t.alloc(rows), C, 1, C, 1, int8_t(weight.valid()), int8_t(bias.valid())};
  t.attrs<NormAttrs>(out) = at;
  norm_forward(x.data(), out.data(), at.mean, at.rstd, weight.valid() ? weight.data() : nullptr,
               bias.valid() ? bias.data() : nullptr, rows, C, 1, 1, eps);
  return out;
}

Var group_norm(Var x, int groups, Var weight, Var bias, real eps) {
  PONY_CHECK(x.valid(), "group_norm: empty input");
  PONY_CHECK(x.ndim() >= 2, "group_norm: input ", x.shape().str(), " must be [N, C, *spatial]");
  const int64_t N = x.shape()[0], C = x.shape()[1];
  PONY_CHECK(groups > 0 && C > 0 && C % groups == 0, "group_norm: input ", x.shape().str(), " has ", C,
             " channels, not divisible into ", groups, " groups");
  PONY_CHECK(eps >= 0, "group_norm: eps ", eps, " is negative");
  check_param("group_norm", x, weight, "weight", C);
  check_param("group_norm", x, bias, "bias", C);
  const int64_t inner = N * C > 0 ? x.numel() / (N * C) : 0;
  PONY_CHECK(inner > 0 && N > 0, "group_norm: input ", x.shape().str(), " is empty");
  Tape& t = *x.tape;
  Var ins[3];
  const int k = collect_inputs(x, weight, bias, ins);
  const int64_t rows = N * groups, len = (C / groups) * inner;
  Var out = t.record("group_norm", x.shape(), std::span<const Var>(ins, size_t(k)), &norm_backward);
  NormAttrs at{t.alloc(rows), t.alloc(rows), len, inner, C, int32_t(groups), int8_t(weight.valid()),
               int8_t(bias.valid())};
  t.attrs<NormAttrs>(out) = at;
  norm_forward(x.data(), out.data(), at.mean, at.rstd, weight.valid() ? weight.data() : nullptr,
               bias.valid() ? bias.data() : nullptr, rows, len, inner, int32_t(groups), eps);
  return out;
}

Var conv2d(Var x, Var w, Var b, int stride, int padding) {
  PONY_CHECK(x.valid() && w.valid(), "conv2d: empty input or weight");
  PONY_CHECK(x.tape == w.tape, "conv2d: input and weight on different tapes");
  PONY_CHECK(x.ndim() == 4 && w.ndim() == 4, "conv2d: input ", x.shape().str(), " vs weight ", w.shape().str(),
             ", expected [N, Cin, H, W] and [Cout, Cin, kh, kw]");
  const Shape& xs = x.shape();
  const Shape& ws = w.shape();
  PONY_CHECK(xs[1] == ws[1], "conv2d: input ", xs.str(), " vs weight ", ws.str(), ": channel counts differ");
  PONY_CHECK(stride >= 1 && padding >= 0, "conv2d: stride ", stride, " and padding ", padding,
             " must be >= 1 and >= 0");
  PONY_CHECK(ws[0] > 0 && ws[1] > 0 && ws[2] > 0 && ws[3] > 0 && xs[0] > 0, "conv2d: empty input ", xs.str(),
             " or weight ", ws.str());
  PONY_CHECK(xs[2] + 2 * padding >= ws[2] && xs[3] + 2 * padding >= ws[3], "conv2d: input ", xs.str(),
             " with padding ", padding, " is smaller than the kernel of weight ", ws.str());
  if (b.valid()) {
    PONY_CHECK(b.tape == x.tape, "conv2d: bias on another tape");
    PONY_CHECK(b.ndim() == 1 && b.shape()[0] == ws[0], "conv2d: bias ", b.shape().str(), " vs weight ", ws.str(),
               ", expected [", ws[0], "]");
  }
  const ConvGeom g = conv_geom(xs, ws, stride, padding);

  Tape& t = *x.tape;
  Var ins[3] = {x, w, b};
  Var out = t.record("conv2d", Shape{g.N, g.Cout, g.Ho, g.Wo}, std::span<const Var>(ins, b.valid() ? 3u : 2u),
                     &conv2d_backward);
  const int64_t P = g.P(), NP = int64_t(g.N) * P, K = g.K();
  const bool save_col = out.requires_grad() && w.requires_grad();
  // For a 1x1, stride-1, unpadded kernel on one sample x itself is the column matrix; inputs are
  // never written, so backward can read it there.
  real* col = x.data();
  if (!g.identity_col()) {
    col = save_col ? t.alloc(K * NP) : scratch(1, K * NP);
    im2col(g, x.data(), col);
  }
  t.attrs<ConvAttrs>(out) = ConvAttrs{save_col ? col : nullptr, stride, padding, int8_t(b.valid())};

  // One product for the whole batch: Y[Cout, N*P] = W[Cout, K] * col[K, N*P].
  real* y = out.data();
  real* yt = g.N == 1 ? y : scratch(0, int64_t(g.Cout) * NP);
  gemm(false, false, g.Cout, NP, K, real(1), w.data(), K, col, NP, real(0), yt, NP);
  const real* bias = b.valid() ? b.data() : nullptr;
  if (g.N == 1) {
    if (bias)
      parallel(g.Cout, P, [&](int64_t c0, int64_t c1) {
        for (int64_t co = c0; co < c1; ++co)
          for (int64_t p = 0; p < P; ++p) y[co * P + p] += bias[co];
      });
  } else {
    parallel(int64_t(g.N) * g.Cout, P, [&](int64_t r0, int64_t r1) {
      for (int64_t r = r0; r < r1; ++r) {
        const int64_t s = r / g.Cout, co = r % g.Cout;
        const real bc = bias ? bias[co] : real(0);
        const real* src = yt + co * NP + s * P;
        real* dst = y + r * P;
        for (int64_t p = 0; p < P; ++p) dst[p] = src[p] + bc;
      }
    });
  }
  return out;
}

Var grid_sample(Var x, Var grid) {
  PONY_CHECK(x.valid() && grid.valid(), "grid_sample: empty input or grid");
  PONY_CHECK(x.tape == grid.tape, "grid_sample: input and grid on different tapes");
  const Shape& xs = x.shape();
  const Shape& gs = grid.shape();
  PONY_CHECK(xs.ndim == 4 && gs.ndim == 4 && gs[3] == 2 && gs[0] == xs[0], "grid_sample: input ", xs.str(),
             " vs grid ", gs.str(), ", expected [N, C, H, W] and [N, Ho, Wo, 2]");
  PONY_CHECK(xs[2] > 0 && xs[3] > 0, "grid_sample: input ", xs.str(), " vs grid ", gs.str(),
             ": empty image");
  Tape& t = *x.tape;
  const int32_t N = xs.dims[0], C = xs.dims[1], H = xs.dims[2], W = xs.dims[3];
  Var out = t.record("grid_sample", Shape{N, C, gs[1], gs[2]}, {x, grid}, &grid_sample_backward);
  const int64_t P = int64_t(gs[1]) * gs[2], HW = int64_t(H) * W;
  const real* xv = x.data();
  const real* gv = grid.data();
  real* y = out.data();
  parallel(int64_t(N) * P, 4 * int64_t(C), [&](int64_t p0, int64_t p1) {
    Taps tp;
    for (int64_t q = p0; q < p1; ++q) {
      const int64_t s = q / P, p = q % P;
      taps_of(gv[2 * q], gv[2 * q + 1], H, W, tp);
      for (int32_t c = 0; c < C; ++c) {
        const real* xc = xv + (s * C + c) * HW;
        real v = 0;
        for (int k = 0; k < 4; ++k) v += tp.wt[k] * xc[tp.idx[k]];
        y[(s * C + c) * P + p] = v;
      }
    }
  });
  return out;
}

PONY_NS_END
