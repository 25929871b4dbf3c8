// skinning.cpp: rest frames, skinning weights, and the fused bone-transform and LBS ops; see
// skinning.h and skinning_kernels.h.
//
// Backward of the chain, per batch element, bones in reverse topological order (children before
// parents, so a parent's transform gradient is complete when it is reached). With T_j = T_p G_j,
// G_j = [Q_j | t_j], Q_j = Rm Rot_j Rm^T, t_j = P - Q_j P:
//   dT_p.R += dT_j.R Q_j^T + dT_j.t t_j^T,  dT_p.t += dT_j.t,
//   dQ_j = T_p.R^T dT_j.R - (T_p.R^T dT_j.t) P^T,  dRot_j = Rm^T dQ_j Rm,
// then the Euler angles: da = <dRot, Rx' Ry Rz>, db = <dRot, Rx Ry' Rz>, dc = <dRot, Rx Ry Rz'>.
// LBS forward: A = W T per batch element on the GEMM (the blended affine of every vertex, saved),
// then v' = A_i (v_i, 1). Backward: dv_i = A_i.R^T g_i, dw_ij = g_i . (T_j v_i), and
// dT_j = sum_i w_ij g_i (v_i, 1)^T, one GEMM W^T X per batch element (X_i = g_i (v_i, 1)^T).
#include "render/skinning.h"

#include <algorithm>
#include <cmath>
#include <cstring>

#include "autodiff/error.h"
#include "autodiff/gemm.h"
#include "autodiff/ops.h"
#include "autodiff/thread_pool.h"
#include "render/skinning_kernels.h"

PONY_NS_BEGIN

namespace {

constexpr int kMaxJoints = 64;
constexpr int64_t kVertexGrain = 2048;

struct BoneAttrs {
  const real* frames;    // [B,J,12]
  const int32_t* links;  // parent [B,J] then order [B,J]
  int32_t B, J;
};

struct LbsAttrs {
  const real* frames;
  const int32_t* links;
  const real* transforms;  // [B,J,12], saved by the forward
  const real* blended;     // [B,V,12] A_i = sum_j w_ij T_j, saved by the forward
  int32_t B, J, V;
  bool shared_vertices, shared_weights;
};

void axis_matrices(const real* ang, real X[9], real Y[9], real Z[9], real dX[9], real dY[9], real dZ[9]) {
  const real ca = std::cos(ang[0]), sa = std::sin(ang[0]), cb = std::cos(ang[1]), sb = std::sin(ang[1]);
  const real cc = std::cos(ang[2]), sc = std::sin(ang[2]);
  const real x[9] = {1, 0, 0, 0, ca, -sa, 0, sa, ca}, dx[9] = {0, 0, 0, 0, -sa, -ca, 0, ca, -sa};
  const real y[9] = {cb, 0, sb, 0, 1, 0, -sb, 0, cb}, dy[9] = {-sb, 0, cb, 0, 0, 0, -cb, 0, -sb};
  const real z[9] = {cc, -sc, 0, sc, cc, 0, 0, 0, 1}, dz[9] = {-sc, -cc, 0, cc, -sc, 0, 0, 0, 0};
  std::memcpy(X, x, sizeof x), std::memcpy(Y, y, sizeof y), std::memcpy(Z, z, sizeof z);
  std::memcpy(dX, dx, sizeof dx), std::memcpy(dY, dy, sizeof dy), std::memcpy(dZ, dz, sizeof dz);
}

void mat3_mul(const real* A, const real* B, real* C) {
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) C[3 * r + c] = A[3 * r] * B[c] + A[3 * r + 1] * B[3 + c] + A[3 * r + 2] * B[6 + c];
}

real frob3(const real* A, const real* B, const real* C, const real* G) {
  real AB[9], ABC[9];
  mat3_mul(A, B, AB);
  mat3_mul(AB, C, ABC);
  real s = 0;
  for (int i = 0; i < 9; ++i) s += ABC[i] * G[i];
  return s;
}

// dang += d<dT, T(angles)>/d angles for one batch element (J bones).
void chain_backward(const real* ang, const real* frames, const int32_t* parent, const int32_t* order, int J,
                    const real* dT_in, real* dang) {
  real T[kMaxJoints * 12], dT[kMaxJoints * 12];
  skin::bone_world_transforms(ang, frames, parent, order, J, T);
  std::memcpy(dT, dT_in, sizeof(real) * size_t(12 * J));
  for (int k = J - 1; k >= 0; --k) {
    const int j = order[k], p = parent[j];
    const real* rest = frames + 12 * j;
    const real* Rm = rest;
    const real* P = rest + 9;
    real Rot[9], G[12];
    skin::euler_xyz_matrix(ang + 3 * j, Rot);
    skin::bone_local(rest, Rot, G);
    const real* d = dT + 12 * j;
    real dQ[9], dt[3];
    if (p >= 0) {
      const real* Tp = T + 12 * p;
      real* dp = dT + 12 * p;
      for (int r = 0; r < 3; ++r) {
        for (int c = 0; c < 3; ++c)
          dp[4 * r + c] += d[4 * r] * G[4 * c] + d[4 * r + 1] * G[4 * c + 1] + d[4 * r + 2] * G[4 * c + 2] +
                           d[4 * r + 3] * G[4 * c + 3];
        dp[4 * r + 3] += d[4 * r + 3];
      }
      for (int r = 0; r < 3; ++r) {
        for (int c = 0; c < 3; ++c) dQ[3 * r + c] = Tp[r] * d[c] + Tp[4 + r] * d[4 + c] + Tp[8 + r] * d[8 + c];
        dt[r] = Tp[r] * d[3] + Tp[4 + r] * d[7] + Tp[8 + r] * d[11];
      }
    } else {
      for (int r = 0; r < 3; ++r) {
        for (int c = 0; c < 3; ++c) dQ[3 * r + c] = d[4 * r + c];
        dt[r] = d[4 * r + 3];
      }
    }
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) dQ[3 * r + c] -= dt[r] * P[c];
    // dRot = Rm^T dQ Rm.
    real tmp[9], dRot[9];
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) tmp[3 * r + c] = Rm[r] * dQ[c] + Rm[3 + r] * dQ[3 + c] + Rm[6 + r] * dQ[6 + c];
    mat3_mul(tmp, Rm, dRot);
    real X[9], Y[9], Z[9], dX[9], dY[9], dZ[9];
    axis_matrices(ang + 3 * j, X, Y, Z, dX, dY, dZ);
    dang[3 * j] += frob3(dX, Y, Z, dRot);
    dang[3 * j + 1] += frob3(X, dY, Z, dRot);
    dang[3 * j + 2] += frob3(X, Y, dZ, dRot);
  }
}

void check_angles(const char* op, Var angles, const RestPose& rest) {
  PONY_CHECK(angles.valid(), op, ": empty angles");
  PONY_CHECK(rest.joints > 0 && rest.joints <= kMaxJoints && rest.batch > 0, op, ": rest pose with ", rest.batch,
             " skeletons of ", rest.joints, " joints (1..", kMaxJoints, " joints)");
  PONY_CHECK(int64_t(rest.frames.size()) == rest.batch * rest.joints * 12 &&
                 int64_t(rest.parent.size()) == rest.batch * rest.joints &&
                 int64_t(rest.order.size()) == rest.batch * rest.joints,
             op, ": inconsistent rest pose (use rest_pose())");
  PONY_CHECK(angles.shape() == Shape({rest.batch, rest.joints, 3}), op, ": angles ", angles.shape().str(), " vs rest pose [",
             rest.batch, ", ", rest.joints, "]: expected [B,J,3]");
}

// Copies the rest frames and links to the arena.
void copy_rest(Tape& t, const RestPose& rest, const real*& frames, const int32_t*& links) {
  const int64_t BJ = rest.batch * rest.joints;
  real* f = t.alloc(BJ * 12);
  std::memcpy(f, rest.frames.data(), sizeof(real) * size_t(BJ * 12));
  int32_t* l = t.alloc_as<int32_t>(2 * BJ);
  std::memcpy(l, rest.parent.data(), sizeof(int32_t) * size_t(BJ));
  std::memcpy(l + BJ, rest.order.data(), sizeof(int32_t) * size_t(BJ));
  frames = f;
  links = l;
}

void bone_transforms_backward(Tape& t, const Node& n) {
  real* ga = t.input_grad(n, 0);
  if (!ga) return;
  const BoneAttrs a = Tape::attrs<BoneAttrs>(n);
  const real* ang = t.input(n, 0).value;
  const int64_t BJ = int64_t(a.B) * a.J;
  for (int64_t b = 0; b < a.B; ++b)
    chain_backward(ang + b * a.J * 3, a.frames + b * a.J * 12, a.links + b * a.J, a.links + BJ + b * a.J, a.J,
                   n.grad + b * a.J * 12, ga + b * a.J * 3);
}

void lbs_backward(Tape& t, const Node& n) {
  real* ga = t.input_grad(n, 0);
  real* gv = t.input_grad(n, 1);
  real* gw = t.input_grad(n, 2);
  if (!ga && !gv && !gw) return;
  const LbsAttrs a = Tape::attrs<LbsAttrs>(n);
  const int J = a.J;
  const int64_t B = a.B, V = a.V;
  const real* ang = t.input(n, 0).value;
  const real* v = t.input(n, 1).value;
  const real* w = t.input(n, 2).value;
  const real* g = n.grad;
  if (gv || gw) {
    // Parallel over vertices, batch inside: shared inputs accumulate in batch order.
    ThreadPool::global().parallel_for(0, V, kVertexGrain, [&](int64_t i0, int64_t i1) {
      for (int64_t i = i0; i < i1; ++i)
        for (int64_t b = 0; b < B; ++b) {
          const real* Tb = a.transforms + b * J * 12;
          const real* vi = v + ((a.shared_vertices ? 0 : b * V) + i) * 3;
          const real* gi = g + (b * V + i) * 3;
          if (gv) {
            const real* A = a.blended + (b * V + i) * 12;
            real* o = gv + ((a.shared_vertices ? 0 : b * V) + i) * 3;
            for (int c = 0; c < 3; ++c) o[c] += A[c] * gi[0] + A[4 + c] * gi[1] + A[8 + c] * gi[2];
          }
          if (gw) {
            real* o = gw + ((a.shared_weights ? 0 : b * V) + i) * J;
            for (int j = 0; j < J; ++j) {
              const real* Tj = Tb + 12 * j;
              real s = 0;
              for (int r = 0; r < 3; ++r)
                s += gi[r] * (Tj[4 * r] * vi[0] + Tj[4 * r + 1] * vi[1] + Tj[4 * r + 2] * vi[2] + Tj[4 * r + 3]);
              o[j] += s;
            }
          }
        }
    });
  }
  if (ga) {
    real* X = t.alloc(std::max<int64_t>(V * 12, 1));
    real dT[kMaxJoints * 12];
    const int64_t BJ = B * J;
    for (int64_t b = 0; b < B; ++b) {
      const real* vb = v + (a.shared_vertices ? 0 : b * V * 3);
      const real* wb = w + (a.shared_weights ? 0 : b * V * J);
      const real* gb = g + b * V * 3;
      ThreadPool::global().parallel_for(0, V, kVertexGrain * 4, [&](int64_t i0, int64_t i1) {
        for (int64_t i = i0; i < i1; ++i)
          for (int r = 0; r < 3; ++r) {
            real* x = X + i * 12 + 4 * r;
            const real gr = gb[3 * i + r];
            x[0] = gr * vb[3 * i];
            x[1] = gr * vb[3 * i + 1];
            x[2] = gr * vb[3 * i + 2];
            x[3] = gr;
          }
      });
      if (V > 0) {
        gemm(true, false, J, 12, V, real(1), wb, J, X, 12, real(0), dT, 12);
      } else {
        std::fill(dT, dT + 12 * J, real(0));
      }
      chain_backward(ang + b * J * 3, a.frames + b * J * 12, a.links + b * J, a.links + BJ + b * J, J, dT,
                     ga + b * J * 3);
    }
  }
}

}  // namespace

void bone_rest_frame(const real* start, const real* end, real* f) {
  double fwd[3] = {double(end[0]) - start[0], double(end[1]) - start[1], double(end[2]) - start[2]};
  double len = std::sqrt(fwd[0] * fwd[0] + fwd[1] * fwd[1] + fwd[2] * fwd[2]);
  if (len < 1e-12) {
    fwd[0] = 0, fwd[1] = 0, fwd[2] = 1;
  } else {
    for (double& x : fwd) x /= len;
  }
  // up = normalize(fwd x ex) = normalize((0, fwd_z, -fwd_y)).
  double up[3] = {0, fwd[2], -fwd[1]};
  double ul = std::sqrt(up[1] * up[1] + up[2] * up[2]);
  if (ul < 1e-9) {  // bone along x: fwd x ey instead
    up[0] = -fwd[2], up[1] = 0, up[2] = fwd[0];
    ul = std::sqrt(up[0] * up[0] + up[2] * up[2]);
  }
  for (double& x : up) x /= ul;
  const double right[3] = {up[1] * fwd[2] - up[2] * fwd[1], up[2] * fwd[0] - up[0] * fwd[2],
                           up[0] * fwd[1] - up[1] * fwd[0]};
  for (int r = 0; r < 3; ++r) {
    f[3 * r] = real(right[r]);
    f[3 * r + 1] = real(up[r]);
    f[3 * r + 2] = real(fwd[r]);
    f[9 + r] = start[r];
  }
}

RestPose rest_pose(std::span<const Skeleton> skeletons) {
  PONY_CHECK(!skeletons.empty(), "rest_pose: no skeletons");
  RestPose rp;
  rp.batch = int64_t(skeletons.size());
  rp.joints = kNumBones;
  const int J = kNumBones;
  rp.frames.resize(size_t(rp.batch * J * 12));
  rp.bones.resize(size_t(rp.batch * J * 6));
  rp.parent.resize(size_t(rp.batch * J));
  rp.order.resize(size_t(rp.batch * J));
  for (int64_t b = 0; b < rp.batch; ++b) {
    const Skeleton& s = skeletons[size_t(b)];
    std::memcpy(rp.bones.data() + b * J * 6, s.bones.data(), sizeof(real) * size_t(J * 6));
    for (int j = 0; j < J; ++j) {
      bone_rest_frame(s.start(j), s.end(j), rp.frames.data() + (b * J + j) * 12);
      const int p = s.parent[size_t(j)];
      PONY_CHECK(p >= -1 && p < J && p != j, "rest_pose: bone ", j, " has parent ", p);
      rp.parent[size_t(b * J + j)] = p;
    }
    // Parents before children: repeatedly take the bones whose parent is placed.
    std::vector<char> placed(size_t(J), 0);
    int n = 0;
    while (n < J) {
      const int before = n;
      for (int j = 0; j < J; ++j) {
        const int p = s.parent[size_t(j)];
        if (!placed[size_t(j)] && (p < 0 || placed[size_t(p)])) {
          placed[size_t(j)] = 1;
          rp.order[size_t(b * J + n++)] = j;
        }
      }
      PONY_CHECK(n > before, "rest_pose: the parent links of skeleton ", b, " form a cycle");
    }
  }
  return rp;
}

Tensor skinning_weights(const real* v, int64_t V, const Skeleton& s, real temperature) {
  PONY_CHECK(temperature > 0, "skinning_weights: temperature ", temperature, " must be positive");
  const int J = kNumBones;
  Tensor w(Shape{V, J});
  real* out = w.data();
  ThreadPool::global().parallel_for(0, V, kVertexGrain, [&](int64_t i0, int64_t i1) {
    for (int64_t i = i0; i < i1; ++i) {
      double logit[kNumBones], mx = -1e300;
      for (int j = 0; j < J; ++j) {
        const real* a = s.start(j);
        const real* e = s.end(j);
        double ab[3], ap[3], dd = 0, t = 0;
        for (int k = 0; k < 3; ++k) {
          ab[k] = double(e[k]) - a[k];
          ap[k] = double(v[3 * i + k]) - a[k];
          dd += ab[k] * ab[k];
          t += ab[k] * ap[k];
        }
        t = dd > 0 ? std::clamp(t / dd, 0.0, 1.0) : 0.0;
        double d2 = 0;
        for (int k = 0; k < 3; ++k) d2 += (ap[k] - t * ab[k]) * (ap[k] - t * ab[k]);
        logit[j] = -std::sqrt(d2 + 1e-6) / double(temperature);
        mx = std::max(mx, logit[j]);
      }
      double sum = 0;
      for (int j = 0; j < J; ++j) sum += (logit[j] = std::exp(logit[j] - mx));
      for (int j = 0; j < J; ++j) out[i * J + j] = real(logit[j] / sum);
    }
  });
  return w;
}

Tensor skinning_weights(const Tensor& vertices, std::span<const Skeleton> skeletons, real temperature) {
  const Shape& sh = vertices.shape();
  PONY_CHECK((sh.ndim == 2 || sh.ndim == 3) && sh[-1] == 3, "skinning_weights: vertices ", sh.str(),
             ", expected [V,3] or [B,V,3]");
  const int64_t B = sh.ndim == 3 ? sh[0] : 1, V = sh[-2];
  PONY_CHECK(int64_t(skeletons.size()) == B, "skinning_weights: ", skeletons.size(), " skeletons for ", B, " meshes");
  Tensor out(sh.ndim == 3 ? Shape{B, V, kNumBones} : Shape{V, kNumBones});
  for (int64_t b = 0; b < B; ++b) {
    const Tensor w = skinning_weights(vertices.data() + b * V * 3, V, skeletons[size_t(b)], temperature);
    std::memcpy(out.data() + b * V * kNumBones, w.data(), sizeof(real) * size_t(w.numel()));
  }
  return out;
}

TopWeights top_k_weights(const Tensor& weights, int k) {
  const Shape& sh = weights.shape();
  PONY_CHECK(sh.ndim == 2 && sh[1] >= 1, "top_k_weights: weights ", sh.str(), ", expected [V,J]");
  const int64_t V = sh[0];
  const int J = int(sh[1]);
  PONY_CHECK(k >= 1 && k <= J, "top_k_weights: k = ", k, " for ", J, " joints");
  TopWeights top;
  top.k = k;
  top.joints.resize(size_t(V * k));
  top.weights.resize(size_t(V * k));
  std::vector<int32_t> idx(static_cast<size_t>(J));
  for (int64_t i = 0; i < V; ++i) {
    const real* w = weights.data() + i * J;
    for (int j = 0; j < J; ++j) idx[size_t(j)] = j;
    std::partial_sort(idx.begin(), idx.begin() + k, idx.end(),
                      [&](int32_t a, int32_t b) { return w[a] > w[b] || (w[a] == w[b] && a < b); });
    double sum = 0;
    for (int q = 0; q < k; ++q) sum += w[idx[size_t(q)]];
    for (int q = 0; q < k; ++q) {
      top.joints[size_t(i * k + q)] = idx[size_t(q)];
      top.weights[size_t(i * k + q)] = sum > 0 ? real(double(w[idx[size_t(q)]]) / sum) : real(q == 0 ? 1 : 0);
    }
  }
  return top;
}

Tensor dense_weights(const TopWeights& top, int joints) {
  PONY_CHECK(top.k > 0 && top.joints.size() == top.weights.size() && top.joints.size() % size_t(top.k) == 0,
             "dense_weights: inconsistent TopWeights");
  const int64_t V = int64_t(top.joints.size()) / top.k;
  Tensor w(Shape{V, joints});
  for (int64_t i = 0; i < V; ++i)
    for (int q = 0; q < top.k; ++q) {
      const int32_t j = top.joints[size_t(i * top.k + q)];
      PONY_CHECK(j >= 0 && j < joints, "dense_weights: joint ", j, " outside [0, ", joints, ")");
      w[i * joints + j] += top.weights[size_t(i * top.k + q)];
    }
  return w;
}

Var bone_transforms(Var angles, const RestPose& rest) {
  const char* op = "bone_transforms";
  check_angles(op, angles, rest);
  Tape& t = *angles.tape;
  const int64_t B = rest.batch;
  const int J = rest.joints;
  Var out = t.record(op, Shape{B, J, 3, 4}, {angles}, &bone_transforms_backward);
  const real* frames;
  const int32_t* links;
  copy_rest(t, rest, frames, links);
  t.attrs<BoneAttrs>(out) = {frames, links, int32_t(B), int32_t(J)};
  for (int64_t b = 0; b < B; ++b)
    skin::bone_world_transforms(angles.data() + b * J * 3, frames + b * J * 12, links + b * J, links + B * J + b * J, J,
                                out.data() + b * J * 12);
  return out;
}

Var linear_blend_skinning(Var angles, Var rest_vertices, Var weights, const RestPose& rest) {
  const char* op = "linear_blend_skinning";
  check_angles(op, angles, rest);
  PONY_CHECK(rest_vertices.valid() && weights.valid() && rest_vertices.tape == angles.tape && weights.tape == angles.tape,
             op, ": operands on different tapes (or empty)");
  const int64_t B = rest.batch;
  const int J = rest.joints;
  const Shape& vs = rest_vertices.shape();
  const Shape& ws = weights.shape();
  PONY_CHECK((vs.ndim == 2 || (vs.ndim == 3 && vs[0] == B)) && vs[-1] == 3, op, ": rest vertices ", vs.str(),
             " vs batch ", B, ": expected [B,V,3] or [V,3]");
  const int64_t V = vs[-2];
  PONY_CHECK((ws.ndim == 2 || (ws.ndim == 3 && ws[0] == B)) && ws[-2] == V && ws[-1] == J, op, ": weights ", ws.str(),
             " vs rest vertices ", vs.str(), " and ", J, " joints: expected [B,V,J] or [V,J]");
  PONY_CHECK(V < INT32_MAX, op, ": ", V, " vertices, too many");
  Tape& t = *angles.tape;
  Var out = t.record(op, Shape{B, V, 3}, {angles, rest_vertices, weights}, &lbs_backward);
  const real* frames;
  const int32_t* links;
  copy_rest(t, rest, frames, links);
  real* T = t.alloc(B * J * 12);
  real* A = t.alloc(std::max<int64_t>(B * V * 12, 1));
  for (int64_t b = 0; b < B; ++b)
    skin::bone_world_transforms(angles.data() + b * J * 3, frames + b * J * 12, links + b * J, links + B * J + b * J, J,
                                T + b * J * 12);
  const bool sv = vs.ndim == 2, sw = ws.ndim == 2;
  t.attrs<LbsAttrs>(out) = {frames, links, T, A, int32_t(B), int32_t(J), int32_t(V), sv, sw};
  const real* v = rest_vertices.data();
  const real* w = weights.data();
  real* o = out.data();
  // Blended affines A_b = W_b T_b ([V,J] x [J,12]) on the GEMM, then one affine per vertex.
  for (int64_t b = 0; b < B && V > 0; ++b)
    gemm(false, false, V, 12, J, real(1), w + (sw ? 0 : b * V * J), J, T + b * J * 12, 12, real(0), A + b * V * 12, 12);
  ThreadPool::global().parallel_for(0, B * V, kVertexGrain * 4, [&](int64_t i0, int64_t i1) {
    for (int64_t bi = i0; bi < i1; ++bi) {
      const int64_t b = bi / V, i = bi % V;
      const real* Ai = A + bi * 12;
      const real* vi = v + ((sv ? 0 : b * V) + i) * 3;
      for (int r = 0; r < 3; ++r)
        o[bi * 3 + r] = Ai[4 * r] * vi[0] + Ai[4 * r + 1] * vi[1] + Ai[4 * r + 2] * vi[2] + Ai[4 * r + 3];
    }
  });
  return out;
}

Var linear_blend_skinning(Var angles, Var rest_vertices, const Tensor& weights, const RestPose& rest) {
  PONY_CHECK(angles.valid(), "linear_blend_skinning: empty angles");
  return linear_blend_skinning(angles, rest_vertices, angles.tape->constant(weights), rest);
}

Var pose_bones(Var transforms, const RestPose& rest) {
  PONY_CHECK(transforms.valid() && transforms.shape() == Shape({rest.batch, rest.joints, 3, 4}), "pose_bones: transforms ",
             transforms.valid() ? transforms.shape().str() : std::string("(empty)"), " vs rest pose [", rest.batch, ", ",
             rest.joints, "]: expected [B,J,3,4]");
  Tape& t = *transforms.tape;
  Var pts = t.constant(Shape{rest.batch, rest.joints, 2, 3}, rest.bones.data());
  Var rot = slice(transforms, -1, 0, 3);                      // [B,J,3,3]
  Var trans = transpose(slice(transforms, -1, 3, 4), -1, -2);  // [B,J,1,3]
  return add(matmul(pts, rot, false, true), trans);
}

Var apply_rigid_pose(Var vertices, Var rotation, Var translation) {
  PONY_CHECK(vertices.valid() && rotation.valid() && translation.valid(), "apply_rigid_pose: empty operand");
  const Shape& vs = vertices.shape();
  PONY_CHECK(vs.ndim == 3 && vs[2] == 3 && rotation.shape() == Shape({vs[0], 3, 3}) &&
                 translation.shape() == Shape({vs[0], 3}),
             "apply_rigid_pose: vertices ", vs.str(), ", rotation ", rotation.shape().str(), ", translation ",
             translation.shape().str(), ": expected [B,V,3], [B,3,3], [B,3]");
  return add(matmul(vertices, rotation, false, true), unsqueeze(translation, 1));
}

PONY_NS_END
