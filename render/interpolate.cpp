// interpolate.cpp: interpolate (dense and compact), pixel lists, gather/scatter; see interpolate.h.
// Dense and compact modes share one implementation: a row list that is either every pixel
// (pix == nullptr) or the PixelList copied to the tape's arena.
#include "render/interpolate.h"

#include <algorithm>
#include <atomic>
#include <cstring>

#include "autodiff/thread_pool.h"
#include "render/raster_backend.h"
#include "render/rasterize.h"

PONY_NS_BEGIN

namespace {

// first = min(first, i), from any thread: the parallel checks report the lowest bad index, as a
// serial scan would.
void lower_to(std::atomic<int64_t>& first, int64_t i) {
  int64_t seen = first.load();
  while (i < seen && !first.compare_exchange_weak(seen, i)) {
  }
}

}  // namespace

void check_pixel_list(const char* op, const PixelList& pl) {
  const std::vector<int64_t>& off = pl.view_offsets;
  PONY_CHECK(pl.views >= 0 && int64_t(off.size()) == pl.views + 1 && off.front() == 0 && off.back() == pl.size(), op,
             ": pixel list of ", pl.size(), " pixels has ", off.size(), " view offsets (",
             off.empty() ? int64_t(-1) : off.front(), " to ", off.empty() ? int64_t(-1) : off.back(), "); expected ",
             pl.views + 1, ", from 0 to ", pl.size());
  for (int v = 0; v < pl.views; ++v)
    PONY_CHECK(off[size_t(v)] <= off[size_t(v) + 1], op, ": pixel list view offsets decrease at view ", v);
  const int64_t HW = int64_t(pl.height) * pl.width, P = pl.size();
  const int32_t* ix = pl.index.data();
  std::atomic<int64_t> first{P};
  ThreadPool::global().parallel_for(0, pl.views, 1, [&](int64_t v0, int64_t v1) {
    for (int64_t v = v0; v < v1; ++v)
      for (int64_t i = off[size_t(v)]; i < off[size_t(v) + 1]; ++i)
        if (ix[i] < v * HW || ix[i] >= (v + 1) * HW || (i > off[size_t(v)] && ix[i] <= ix[i - 1])) {
          lower_to(first, i);
          break;
        }
  });
  const int64_t bad = first.load();
  PONY_CHECK(bad == P, op, ": pixel list entry ", bad, " (pixel ", bad < P ? ix[bad] : -1,
             ") is outside its view's pixels or not above the entry before it");
}

namespace {

constexpr int64_t kRowGrain = 4096;

struct InterpAttrs {
  const int32_t* pix;       // null: dense
  const int64_t* view_off;  // [N+1] row offsets per view (compact mode)
  const int32_t* faces;
  int32_t C, V, N, HW;
  bool shared;
};

struct Rows {
  const int32_t* pix;
  const int64_t* view_off;
  int64_t HW;
  int64_t pixel(int64_t i) const { return pix ? int64_t(pix[i]) : i; }
  int64_t begin(int64_t view) const { return pix ? view_off[view] : view * HW; }
  int64_t end(int64_t view) const { return pix ? view_off[view + 1] : (view + 1) * HW; }
};

void check_rast(const char* op, const Shape& s) {
  PONY_CHECK(s.ndim == 4 && s[3] == 4, op, ": rast must be [N,H,W,4], got ", s.str());
}

void check_list(const char* op, const PixelList& pl, const Shape& rast) {
  PONY_CHECK(pl.views == rast[0] && pl.height == rast[1] && pl.width == rast[2], op, ": pixel list for [", pl.views,
             ", ", pl.height, ", ", pl.width, "] vs rast ", rast.str());
  check_pixel_list(op, pl);
}

// The first of rows [0, nrows) whose pixel has a face id of F or more, or -1 when there is none.
// Every op that reads face ids from rast checks them; it reads every row, so it runs on the pool.
int64_t first_bad_face_row(const real* rast, const Rows& rows, int64_t nrows, int64_t F) {
  std::atomic<int64_t> first{nrows};
  ThreadPool::global().parallel_for(0, nrows, 4 * kRowGrain, [&](int64_t b, int64_t e) {
    for (int64_t i = b; i < e; ++i)
      if (rast_face(rast + rows.pixel(i) * 4) >= F) {
        lower_to(first, i);
        return;
      }
  });
  return first.load() < nrows ? first.load() : -1;
}

// Copies a pixel list's indices and view offsets to the arena.
void copy_list(Tape& t, const PixelList& pl, const int32_t*& pix, const int64_t*& off) {
  int32_t* p = t.alloc_as<int32_t>(std::max<int64_t>(pl.size(), 1));
  std::copy(pl.index.begin(), pl.index.end(), p);  // memcpy from an empty vector's null is UB
  int64_t* o = t.alloc_as<int64_t>(pl.views + 1);
  std::memcpy(o, pl.view_offsets.data(), sizeof(int64_t) * size_t(pl.views + 1));
  pix = p;
  off = o;
}

void interp_backward(Tape& t, const Node& n) {
  real* ga = t.input_grad(n, 0);
  real* gr = t.input_grad(n, 1);
  if (!ga && !gr) return;
  ProfileScope ps(render_profile().backward);
  const InterpAttrs a = Tape::attrs<InterpAttrs>(n);
  const real* attr = t.input(n, 0).value;
  const real* rast = t.input(n, 1).value;
  const real* g = n.grad;
  const int C = a.C;
  const Rows rows{a.pix, a.view_off, a.HW};
  const int64_t VC = int64_t(a.V) * C;
  // Shared attributes: one scratch slice per view, summed over views in order afterwards.
  real* scratch = nullptr;
  if (ga && a.shared && a.N > 1) {
    scratch = t.alloc(int64_t(a.N) * VC);
    std::memset(scratch, 0, sizeof(real) * size_t(a.N * VC));
  }
  // rast's gradient for row i (the barycentrics' share).
  const auto rast_grad = [&](int64_t i, int64_t p, const real* A, const int64_t* v) {
    const real* gi = g + i * C;
    const real* A0 = A + v[0] * C;
    const real* A1 = A + v[1] * C;
    const real* A2 = A + v[2] * C;
    real s0 = 0, s1 = 0;
    for (int c = 0; c < C; ++c) {
      s0 += gi[c] * (A0[c] - A2[c]);
      s1 += gi[c] * (A1[c] - A2[c]);
    }
    gr[p * 4] += s0;
    gr[p * 4 + 1] += s1;
  };
  // With fewer views than threads, rast's gradient runs over rows on its own first; otherwise
  // one pass per view serves both gradients (rows read once). Either way each element gets the
  // same terms in the same order: a view's rows write only its own pixels of gr and its own
  // slice of ga (or scratch), in row order.
  const bool gr_by_rows = gr && a.N < ThreadPool::global().size();
  if (gr_by_rows) {
    ThreadPool::global().parallel_for(0, n.numel() / C, kRowGrain, [&](int64_t b, int64_t e) {
      for (int64_t i = b; i < e; ++i) {
        const int64_t p = rows.pixel(i);
        const int f = rast_face(rast + p * 4);
        if (f < 0) continue;
        const int64_t v[3] = {a.faces[f * 3], a.faces[f * 3 + 1], a.faces[f * 3 + 2]};
        rast_grad(i, p, attr + (a.shared ? 0 : (p / a.HW) * VC), v);
      }
    });
    if (!ga) return;
  }
  ThreadPool::global().parallel_for(0, a.N, 1, [&](int64_t v0, int64_t v1) {
    for (int64_t view = v0; view < v1; ++view) {
      const real* A = attr + (a.shared ? 0 : view * VC);
      real* dst = !ga ? nullptr : scratch ? scratch + view * VC : (a.shared ? ga : ga + view * VC);
      for (int64_t i = rows.begin(view); i < rows.end(view); ++i) {
        const int64_t p = rows.pixel(i);
        const real* r = rast + p * 4;
        const int f = rast_face(r);
        if (f < 0) continue;
        const int64_t v[3] = {a.faces[f * 3], a.faces[f * 3 + 1], a.faces[f * 3 + 2]};
        if (gr && !gr_by_rows) rast_grad(i, p, A, v);
        if (dst) {
          const real* gi = g + i * C;
          const real b[3] = {r[0], r[1], real(1) - r[0] - r[1]};
          for (int k = 0; k < 3; ++k) {
            real* d = dst + v[k] * C;
            for (int c = 0; c < C; ++c) d[c] += b[k] * gi[c];
          }
        }
      }
    }
  });
  if (scratch) {
    ThreadPool::global().parallel_for(0, VC, 1 << 14, [&](int64_t b, int64_t e) {
      for (int64_t j = b; j < e; ++j) {
        real s = 0;
        for (int64_t view = 0; view < a.N; ++view) s += scratch[view * VC + j];
        ga[j] += s;
      }
    });
  }
}

Var interpolate_impl(const char* op, Var attr, Var rast, std::span<const int32_t> faces, const PixelList* pl) {
  PONY_CHECK(attr.valid() && rast.valid() && attr.tape == rast.tape, op, ": operands on different tapes (or empty)");
  const Shape& as = attr.shape();
  const Shape& rs = rast.shape();
  check_rast(op, rs);
  const int64_t N = rs[0], HW = rs[1] * rs[2];
  const bool shared = as.ndim == 2;
  PONY_CHECK(shared || (as.ndim == 3 && as[0] == N), op, ": attr ", as.str(), " vs rast ", rs.str(),
             ": attr must be [V,C] or [N,V,C]");
  const int64_t V = shared ? as[0] : as[1], C = shared ? as[1] : as[2];
  PONY_CHECK(faces.size() % 3 == 0, op, ": faces has ", faces.size(), " indices, not a multiple of 3");
  const int64_t F = int64_t(faces.size() / 3);
  for (size_t i = 0; i < faces.size(); ++i)
    PONY_CHECK(faces[i] >= 0 && faces[i] < V, op, ": face ", i / 3, " has vertex ", faces[i], ", attr ", as.str(),
               " has ", V);
  if (pl) check_list(op, *pl, rs);
  // Every face id the op reads (the listed pixels', or every pixel's) must exist.
  const real* rv = rast.data();
  const int64_t nrows = pl ? pl->size() : N * HW;
  const Rows check_rows{pl ? pl->index.data() : nullptr, nullptr, HW};
  const int64_t bad = first_bad_face_row(rv, check_rows, nrows, F);
  PONY_CHECK(bad < 0, op, ": rast pixel ", check_rows.pixel(bad), " has face ", rast_face(rv + check_rows.pixel(bad) * 4),
             " but faces has ", F);
  Tape& t = *attr.tape;
  ProfileScope ps(render_profile().interpolate);
  const Shape out_shape = pl ? Shape{pl->size(), C} : Shape{N, rs[1], rs[2], C};
  Var out = t.record(op, out_shape, {attr, rast}, &interp_backward);
  InterpAttrs at{nullptr, nullptr, nullptr, int32_t(C), int32_t(V), int32_t(N), int32_t(HW), shared};
  if (pl) copy_list(t, *pl, at.pix, at.view_off);
  int32_t* fcopy = t.alloc_as<int32_t>(std::max<int64_t>(F * 3, 1));
  std::copy(faces.begin(), faces.end(), fcopy);
  at.faces = fcopy;
  t.attrs<InterpAttrs>(out) = at;
  const Rows rows{at.pix, at.view_off, HW};
  const real* A = attr.data();
  real* o = out.data();
  ThreadPool::global().parallel_for(0, nrows, kRowGrain, [&](int64_t b, int64_t e) {
    for (int64_t i = b; i < e; ++i) {
      const int64_t p = rows.pixel(i);
      const real* r = rv + p * 4;
      const int f = rast_face(r);
      real* oi = o + i * C;
      if (f < 0) {
        for (int c = 0; c < C; ++c) oi[c] = 0;
        continue;
      }
      const real* Av = A + (shared ? 0 : (p / HW) * V * C);
      const real* A0 = Av + int64_t(fcopy[f * 3]) * C;
      const real* A1 = Av + int64_t(fcopy[f * 3 + 1]) * C;
      const real* A2 = Av + int64_t(fcopy[f * 3 + 2]) * C;
      const real b0 = r[0], b1 = r[1], b2 = real(1) - r[0] - r[1];
      for (int c = 0; c < C; ++c) oi[c] = b0 * A0[c] + b1 * A1[c] + b2 * A2[c];
    }
  });
  return out;
}

// ---- gather / scatter ----

struct ListAttrs {
  const int32_t* pix;
  int64_t P;
  int32_t C;
};

void gather_backward(Tape& t, const Node& n) {
  real* gi = t.input_grad(n, 0);
  if (!gi) return;
  ProfileScope ps(render_profile().backward);
  const ListAttrs a = Tape::attrs<ListAttrs>(n);
  ThreadPool::global().parallel_for(0, a.P, kRowGrain, [&](int64_t b, int64_t e) {
    for (int64_t i = b; i < e; ++i)
      for (int c = 0; c < a.C; ++c) gi[int64_t(a.pix[i]) * a.C + c] += n.grad[i * a.C + c];
  });
}

void scatter_backward(Tape& t, const Node& n) {
  real* gv = t.input_grad(n, 0);
  if (!gv) return;
  ProfileScope ps(render_profile().backward);
  const ListAttrs a = Tape::attrs<ListAttrs>(n);
  ThreadPool::global().parallel_for(0, a.P, kRowGrain, [&](int64_t b, int64_t e) {
    for (int64_t i = b; i < e; ++i)
      for (int c = 0; c < a.C; ++c) gv[i * a.C + c] += n.grad[int64_t(a.pix[i]) * a.C + c];
  });
}

struct FaceGatherAttrs {
  const int32_t* pix;
  const int64_t* view_off;  // [N+1] list offsets per view
  int64_t P;
  int32_t C, F, HW, N;
  bool shared;
};

void face_gather_backward(Tape& t, const Node& n) {
  real* gf = t.input_grad(n, 0);
  if (!gf) return;
  ProfileScope ps(render_profile().backward);
  const FaceGatherAttrs a = Tape::attrs<FaceGatherAttrs>(n);
  const real* rast = t.input(n, 1).value;
  // Several pixels share a face, so each face's sum runs in list order. Per-view face values
  // are disjoint slices: one view per task. Shared ones are summed serially.
  const auto view_rows = [&](int64_t i0, int64_t i1) {
    for (int64_t i = i0; i < i1; ++i) {
      const int64_t p = a.pix[i];
      const int f = rast_face(rast + p * 4);
      if (f < 0) continue;
      real* d = gf + ((a.shared ? 0 : (p / a.HW) * a.F) + f) * a.C;
      for (int c = 0; c < a.C; ++c) d[c] += n.grad[i * a.C + c];
    }
  };
  if (a.shared) {
    view_rows(0, a.P);
    return;
  }
  ThreadPool::global().parallel_for(0, a.N, 1, [&](int64_t v0, int64_t v1) {
    for (int64_t v = v0; v < v1; ++v) view_rows(a.view_off[v], a.view_off[v + 1]);
  });
}

}  // namespace

PixelList covered_pixels(Var rast) {
  PONY_CHECK(rast.valid(), "covered_pixels: empty variable");
  check_rast("covered_pixels", rast.shape());
  const Shape& s = rast.shape();
  PixelList pl;
  pl.views = int(s[0]);
  pl.height = int(s[1]);
  pl.width = int(s[2]);
  const int64_t HW = s[1] * s[2];
  PONY_CHECK(s[0] * HW < (int64_t(1) << 31), "covered_pixels: rast ", s.str(), " has too many pixels for int32");
  const real* r = rast.data();
  // Two passes on the pool, one view per task: count each view's pixels, then fill its part.
  pl.view_offsets.assign(size_t(pl.views + 1), 0);
  ThreadPool::global().parallel_for(0, s[0], 1, [&](int64_t v0, int64_t v1) {
    for (int64_t v = v0; v < v1; ++v) {
      int64_t n = 0;
      for (int64_t p = v * HW; p < (v + 1) * HW; ++p) n += r[p * 4 + 3] > 0;
      pl.view_offsets[size_t(v + 1)] = n;
    }
  });
  for (int v = 0; v < pl.views; ++v) pl.view_offsets[size_t(v + 1)] += pl.view_offsets[size_t(v)];
  pl.index.resize(size_t(pl.view_offsets[size_t(pl.views)]));
  ThreadPool::global().parallel_for(0, s[0], 1, [&](int64_t v0, int64_t v1) {
    for (int64_t v = v0; v < v1; ++v) {
      int32_t* out = pl.index.data() + pl.view_offsets[size_t(v)];
      for (int64_t p = v * HW; p < (v + 1) * HW; ++p)
        if (r[p * 4 + 3] > 0) *out++ = int32_t(p);
    }
  });
  return pl;
}

Var interpolate(Var attr, Var rast, std::span<const int32_t> faces) {
  return interpolate_impl("interpolate", attr, rast, faces, nullptr);
}

Var interpolate_pixels(Var attr, Var rast, std::span<const int32_t> faces, const PixelList& pixels) {
  return interpolate_impl("interpolate_pixels", attr, rast, faces, &pixels);
}

Var gather_pixels(Var image, const PixelList& pl) {
  PONY_CHECK(image.valid(), "gather_pixels: empty variable");
  const Shape& s = image.shape();
  PONY_CHECK(s.ndim == 4 && s[0] == pl.views && s[1] == pl.height && s[2] == pl.width, "gather_pixels: image ",
             s.str(), " vs pixel list [", pl.views, ", ", pl.height, ", ", pl.width, "]");
  check_pixel_list("gather_pixels", pl);
  Tape& t = *image.tape;
  const int64_t C = s[3], P = pl.size();
  Var out = t.record("gather_pixels", Shape{P, C}, {image}, &gather_backward);
  const int32_t* pix;
  const int64_t* off;
  copy_list(t, pl, pix, off);
  t.attrs<ListAttrs>(out) = {pix, P, int32_t(C)};
  const real* in = image.data();
  real* o = out.data();
  ThreadPool::global().parallel_for(0, P, kRowGrain, [&](int64_t b, int64_t e) {
    for (int64_t i = b; i < e; ++i)
      for (int64_t c = 0; c < C; ++c) o[i * C + c] = in[int64_t(pix[i]) * C + c];
  });
  return out;
}

Var scatter_pixels(Var values, const PixelList& pl) {
  PONY_CHECK(values.valid(), "scatter_pixels: empty variable");
  const Shape& s = values.shape();
  PONY_CHECK(s.ndim == 2 && s[0] == pl.size(), "scatter_pixels: values ", s.str(), " vs pixel list of ", pl.size(),
             " pixels");
  check_pixel_list("scatter_pixels", pl);
  Tape& t = *values.tape;
  const int64_t C = s[1], P = pl.size();
  ProfileScope ps(render_profile().interpolate);
  Var out = t.record("scatter_pixels", Shape{pl.views, pl.height, pl.width, C}, {values}, &scatter_backward);
  const int32_t* pix;
  const int64_t* off;
  copy_list(t, pl, pix, off);
  t.attrs<ListAttrs>(out) = {pix, P, int32_t(C)};
  real* o = out.data();
  const real* in = values.data();
  // Listed pixels are distinct, so rows can be written in any order.
  ThreadPool::global().parallel_for(0, out.numel(), 1 << 16, [&](int64_t b, int64_t e) {
    std::memset(o + b, 0, sizeof(real) * size_t(e - b));
  });
  ThreadPool::global().parallel_for(0, P, kRowGrain, [&](int64_t b, int64_t e) {
    for (int64_t i = b; i < e; ++i)
      for (int64_t c = 0; c < C; ++c) o[int64_t(pix[i]) * C + c] = in[i * C + c];
  });
  return out;
}

Var gather_face_values(Var face_values, Var rast, const PixelList& pl) {
  PONY_CHECK(face_values.valid() && rast.valid() && face_values.tape == rast.tape,
             "gather_face_values: operands on different tapes (or empty)");
  const Shape& fs = face_values.shape();
  const Shape& rs = rast.shape();
  check_rast("gather_face_values", rs);
  check_list("gather_face_values", pl, rs);
  const bool shared = fs.ndim == 2;
  PONY_CHECK(shared || (fs.ndim == 3 && fs[0] == rs[0]), "gather_face_values: face values ", fs.str(), " vs rast ",
             rs.str(), ": expected [F,C] or [N,F,C]");
  const int64_t F = shared ? fs[0] : fs[1], C = shared ? fs[1] : fs[2], HW = rs[1] * rs[2];
  const real* rv = rast.data();
  const Rows check_rows{pl.index.data(), nullptr, HW};
  const int64_t bad = first_bad_face_row(rv, check_rows, pl.size(), F);
  PONY_CHECK(bad < 0, "gather_face_values: pixel ", check_rows.pixel(bad), " has face ",
             rast_face(rv + check_rows.pixel(bad) * 4), ", face values ", fs.str(), " has ", F);
  Tape& t = *face_values.tape;
  const int64_t P = pl.size();
  Var out = t.record("gather_face_values", Shape{P, C}, {face_values, rast}, &face_gather_backward);
  const int32_t* pix;
  const int64_t* off;
  copy_list(t, pl, pix, off);
  t.attrs<FaceGatherAttrs>(out) = {pix, off, P, int32_t(C), int32_t(F), int32_t(HW), int32_t(pl.views), shared};
  const real* fv = face_values.data();
  real* o = out.data();
  ThreadPool::global().parallel_for(0, P, kRowGrain, [&](int64_t b, int64_t e) {
    for (int64_t i = b; i < e; ++i) {
      const int64_t p = pix[i];
      const int f = rast_face(rv + p * 4);
      for (int64_t c = 0; c < C; ++c)
        o[i * C + c] = f < 0 ? real(0) : fv[((shared ? 0 : (p / HW) * F) + f) * C + c];
    }
  });
  return out;
}

PONY_NS_END
