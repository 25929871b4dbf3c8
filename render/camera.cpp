// camera.cpp: perspective matrix, w2c assembly, mvp and vertex projection ops with their backward.
// Backward accumulations are parallel over the destination (vertex or view) with a fixed inner
// order, so the gradients are the same bits run to run.
#include "render/camera.h"

#include <cmath>

#include "autodiff/thread_pool.h"

PONY_NS_BEGIN

namespace {

constexpr int64_t kVertexGrain = 4096;

struct MvpAttrs {
  Perspective p;  // the matrix is rebuilt in backward: 16 reals do not fit the attrs block
};

struct ProjectAttrs {
  int32_t views, verts;
  bool shared;  // vertices [V,3] seen by every view
};

void check_mats(const char* op, const Shape& s, int rows, int cols) {
  PONY_CHECK(s.ndim == 3 && s[1] == rows && s[2] == cols, op, ": expected [N,", rows, ",", cols, "], got ", s.str());
}

void w2c_backward(Tape& t, const Node& n) {
  real* gr = t.input_grad(n, 0);
  real* gt = t.input_grad(n, 1);
  const int64_t views = n.shape[0];
  const real* g = n.grad;
  for (int64_t v = 0; v < views; ++v) {
    const real* gv = g + v * 16;
    for (int i = 0; i < 3; ++i) {
      if (gr)
        for (int j = 0; j < 3; ++j) gr[v * 9 + i * 3 + j] += gv[i * 4 + j];
      if (gt) gt[v * 3 + i] += gv[i * 4 + 3];
    }
  }
}

void mvp_backward(Tape& t, const Node& n) {
  real* gw = t.input_grad(n, 0);
  if (!gw) return;
  const Tensor Pm = perspective_matrix(Tape::attrs<MvpAttrs>(n).p);
  const real* P = Pm.data();
  const int64_t views = n.shape[0];
  for (int64_t v = 0; v < views; ++v) {
    const real* g = n.grad + v * 16;
    // out = P w  =>  dw = P^T g
    for (int i = 0; i < 4; ++i)
      for (int j = 0; j < 4; ++j) {
        real s = 0;
        for (int k = 0; k < 4; ++k) s += P[k * 4 + i] * g[k * 4 + j];
        gw[v * 16 + i * 4 + j] += s;
      }
  }
}

void project_backward(Tape& t, const Node& n) {
  const ProjectAttrs a = Tape::attrs<ProjectAttrs>(n);
  real* gv = t.input_grad(n, 0);
  real* gm = t.input_grad(n, 1);
  const real* p = t.input(n, 0).value;
  const real* m = t.input(n, 1).value;
  const real* g = n.grad;
  const int64_t V = a.verts, N = a.views;
  if (gv) {
    // d p_c = sum_r g_r M[r][c]; shared vertices sum over views in view order.
    ThreadPool::global().parallel_for(0, a.shared ? V : N * V, kVertexGrain, [&](int64_t b, int64_t e) {
      for (int64_t i = b; i < e; ++i) {
        real acc[3] = {0, 0, 0};
        const int64_t n0 = a.shared ? 0 : i / V, n1 = a.shared ? N : n0 + 1;
        const int64_t vi = a.shared ? i : i % V;
        for (int64_t k = n0; k < n1; ++k) {
          const real* gr = g + (k * V + vi) * 4;
          const real* M = m + k * 16;
          for (int c = 0; c < 3; ++c)
            acc[c] += gr[0] * M[c] + gr[1] * M[4 + c] + gr[2] * M[8 + c] + gr[3] * M[12 + c];
        }
        for (int c = 0; c < 3; ++c) gv[i * 3 + c] += acc[c];
      }
    });
  }
  if (gm) {
    ThreadPool::global().parallel_for(0, N, 1, [&](int64_t b, int64_t e) {
      for (int64_t k = b; k < e; ++k) {
        real acc[16] = {};
        const real* pk = a.shared ? p : p + k * V * 3;
        for (int64_t vi = 0; vi < V; ++vi) {
          const real* gr = g + (k * V + vi) * 4;
          const real* q = pk + vi * 3;
          for (int r = 0; r < 4; ++r) {
            acc[r * 4 + 0] += gr[r] * q[0];
            acc[r * 4 + 1] += gr[r] * q[1];
            acc[r * 4 + 2] += gr[r] * q[2];
            acc[r * 4 + 3] += gr[r];
          }
        }
        for (int i = 0; i < 16; ++i) gm[k * 16 + i] += acc[i];
      }
    });
  }
}

}  // namespace

Tensor perspective_matrix(const Perspective& p) {
  PONY_CHECK(p.fov_y_deg > 0 && p.fov_y_deg < 180, "perspective_matrix: fov_y_deg ", p.fov_y_deg, " not in (0, 180)");
  PONY_CHECK(p.aspect > 0 && p.near > 0 && p.far > p.near, "perspective_matrix: need aspect > 0 and 0 < near < far, got ",
             p.aspect, ", ", p.near, ", ", p.far);
  const double th = std::tan(p.fov_y_deg * M_PI / 360.0);
  Tensor m(Shape{4, 4});
  m[0] = real(1.0 / (th * p.aspect));
  m[5] = real(-1.0 / th);
  m[10] = real(-(p.far + p.near) / (p.far - p.near));
  m[11] = real(-2.0 * p.far * p.near / (p.far - p.near));
  m[14] = real(-1);
  return m;
}

Var w2c_from_rt(Var rotation, Var translation) {
  PONY_CHECK(rotation.valid() && translation.valid() && rotation.tape == translation.tape,
             "w2c_from_rt: operands on different tapes (or empty)");
  check_mats("w2c_from_rt", rotation.shape(), 3, 3);
  const Shape& ts = translation.shape();
  PONY_CHECK(ts.ndim == 2 && ts[0] == rotation.shape()[0] && ts[1] == 3, "w2c_from_rt: rotation ",
             rotation.shape().str(), " vs translation ", ts.str(), ": expected [N,3,3] and [N,3]");
  const int64_t N = ts[0];
  Tape& t = *rotation.tape;
  Var out = t.record("w2c_from_rt", Shape{N, 4, 4}, {rotation, translation}, &w2c_backward);
  const real* R = rotation.data();
  const real* tr = translation.data();
  real* o = out.data();
  for (int64_t v = 0; v < N; ++v) {
    real* m = o + v * 16;
    for (int i = 0; i < 3; ++i) {
      for (int j = 0; j < 3; ++j) m[i * 4 + j] = R[v * 9 + i * 3 + j];
      m[i * 4 + 3] = tr[v * 3 + i];
    }
    m[12] = m[13] = m[14] = 0;
    m[15] = 1;
  }
  return out;
}

Var camera_mvp(Var w2c, const Perspective& p) {
  PONY_CHECK(w2c.valid(), "camera_mvp: empty variable");
  check_mats("camera_mvp", w2c.shape(), 4, 4);
  const Tensor P = perspective_matrix(p);
  const int64_t N = w2c.shape()[0];
  Tape& t = *w2c.tape;
  Var out = t.record("camera_mvp", w2c.shape(), {w2c}, &mvp_backward);
  const real* w = w2c.data();
  real* o = out.data();
  for (int64_t v = 0; v < N; ++v)
    for (int i = 0; i < 4; ++i)
      for (int j = 0; j < 4; ++j) {
        real s = 0;
        for (int k = 0; k < 4; ++k) s += P[i * 4 + k] * w[v * 16 + k * 4 + j];
        o[v * 16 + i * 4 + j] = s;
      }
  t.attrs<MvpAttrs>(out) = {p};
  return out;
}

Var project_vertices(Var vertices, Var mvp) {
  PONY_CHECK(vertices.valid() && mvp.valid() && vertices.tape == mvp.tape,
             "project_vertices: operands on different tapes (or empty)");
  const Shape& vs = vertices.shape();
  const Shape& ms = mvp.shape();
  PONY_CHECK(ms.ndim == 3 && ms[1] == 4 && ms[2] == 4, "project_vertices: vertices ", vs.str(), " vs mvp ", ms.str(),
             ": mvp must be [N,4,4]");
  const bool shared = vs.ndim == 2;
  PONY_CHECK((shared && vs[1] == 3) || (vs.ndim == 3 && vs[0] == ms[0] && vs[2] == 3), "project_vertices: vertices ",
             vs.str(), " vs mvp ", ms.str(), ": vertices must be [V,3] or [N,V,3]");
  const int64_t N = ms[0], V = shared ? vs[0] : vs[1];
  Tape& t = *vertices.tape;
  Var out = t.record("project_vertices", Shape{N, V, 4}, {vertices, mvp}, &project_backward);
  t.attrs<ProjectAttrs>(out) = {int32_t(N), int32_t(V), shared};
  const real* p = vertices.data();
  const real* m = mvp.data();
  real* o = out.data();
  ThreadPool::global().parallel_for(0, N * V, kVertexGrain, [&](int64_t b, int64_t e) {
    for (int64_t i = b; i < e; ++i) {
      const int64_t k = i / V, vi = i % V;
      const real* q = shared ? p + vi * 3 : p + i * 3;
      const real* M = m + k * 16;
      for (int r = 0; r < 4; ++r) o[i * 4 + r] = M[r * 4] * q[0] + M[r * 4 + 1] * q[1] + M[r * 4 + 2] * q[2] + M[r * 4 + 3];
    }
  });
  return out;
}

PONY_NS_END
