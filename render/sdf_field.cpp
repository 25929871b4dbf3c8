// sdf_field.cpp: mirroring, the ellipsoid prior and its derivatives, Eikonal sampling; see
// sdf_field.h. With u = scale * q, n = ||u||, s2 = scale^2:
//   prior = r - n,  grad = -s2 q / n,  Hessian = -(diag(s2) / n - (s2 q)(s2 q)^T / n^3).
#include "render/sdf_field.h"

#include <algorithm>
#include <cmath>
#include <numeric>
#include <vector>

#include "autodiff/error.h"
#include "autodiff/ops.h"
#include "autodiff/thread_pool.h"

PONY_NS_BEGIN

namespace {

constexpr int64_t kGrain = 8192;

struct PriorAttrs {
  real radius;
  real s[3];
};

void check_points(const char* op, Var p) {
  PONY_CHECK(p.valid() && p.ndim() == 2 && p.shape()[1] == 3, op, ": points ",
             p.valid() ? p.shape().str() : std::string("(empty)"), ", expected [N,3]");
}

// Shared pieces per point: s2 q (into w) and n; returns false at n == 0.
inline bool prior_terms(const real* q, const real* s, real* w, real& n) {
  real sq = 0;
  for (int k = 0; k < 3; ++k) {
    const real u = s[k] * q[k];
    sq += u * u;
    w[k] = s[k] * s[k] * q[k];
  }
  n = std::sqrt(sq);
  return n > 0;
}

void prior_backward(Tape& t, const Node& nd) {
  real* gq = t.input_grad(nd, 0);
  if (!gq) return;
  const PriorAttrs a = Tape::attrs<PriorAttrs>(nd);
  const real* q = t.input(nd, 0).value;
  ThreadPool::global().parallel_for(0, nd.shape[0], kGrain, [&](int64_t b, int64_t e) {
    for (int64_t i = b; i < e; ++i) {
      real w[3], n;
      if (!prior_terms(q + 3 * i, a.s, w, n)) continue;
      for (int k = 0; k < 3; ++k) gq[3 * i + k] -= nd.grad[i] * w[k] / n;
    }
  });
}

void prior_gradient_backward(Tape& t, const Node& nd) {
  real* gq = t.input_grad(nd, 0);
  if (!gq) return;
  const PriorAttrs a = Tape::attrs<PriorAttrs>(nd);
  const real* q = t.input(nd, 0).value;
  ThreadPool::global().parallel_for(0, nd.shape[0], kGrain, [&](int64_t b, int64_t e) {
    for (int64_t i = b; i < e; ++i) {
      real w[3], n;
      if (!prior_terms(q + 3 * i, a.s, w, n)) continue;
      const real* g = nd.grad + 3 * i;
      const real wg = w[0] * g[0] + w[1] * g[1] + w[2] * g[2];
      for (int k = 0; k < 3; ++k) gq[3 * i + k] += -(a.s[k] * a.s[k] * g[k]) / n + w[k] * wg / (n * n * n);
    }
  });
}

Tensor x_signs(Var p) {
  const int64_t N = p.shape()[0];
  Tensor s(Shape{N, 3});
  const real* x = p.data();
  for (int64_t i = 0; i < N; ++i) {
    s[3 * i] = x[3 * i] > 0 ? real(1) : (x[3 * i] < 0 ? real(-1) : real(0));
    s[3 * i + 1] = 1;
    s[3 * i + 2] = 1;
  }
  return s;
}

}  // namespace

Var mirror_x(Var points) {
  check_points("mirror_x", points);
  return mul(points, points.tape->constant(x_signs(points)));
}

Dual dual_mirror_x(const Dual& p) {
  check_points("dual_mirror_x", p.value);
  Var s = p.value.tape->constant(x_signs(p.value));
  return {mul(p.value, s), mul(p.tangent, unsqueeze(s, 1))};
}

Var ellipsoid_prior(Var q, const EllipsoidPrior& pr) {
  const char* op = "ellipsoid_prior";
  check_points(op, q);
  Tape& t = *q.tape;
  const int64_t N = q.shape()[0];
  Var out = t.record(op, Shape{N, 1}, {q}, &prior_backward);
  const PriorAttrs a{pr.radius, {pr.scale[0], pr.scale[1], pr.scale[2]}};
  t.attrs<PriorAttrs>(out) = a;
  const real* x = q.data();
  real* o = out.data();
  ThreadPool::global().parallel_for(0, N, kGrain, [&](int64_t b, int64_t e) {
    for (int64_t i = b; i < e; ++i) {
      real w[3], n;
      prior_terms(x + 3 * i, a.s, w, n);
      o[i] = a.radius - n;
    }
  });
  return out;
}

Var ellipsoid_prior_gradient(Var q, const EllipsoidPrior& pr) {
  const char* op = "ellipsoid_prior_gradient";
  check_points(op, q);
  Tape& t = *q.tape;
  const int64_t N = q.shape()[0];
  Var out = t.record(op, Shape{N, 3}, {q}, &prior_gradient_backward);
  const PriorAttrs a{pr.radius, {pr.scale[0], pr.scale[1], pr.scale[2]}};
  t.attrs<PriorAttrs>(out) = a;
  const real* x = q.data();
  real* o = out.data();
  ThreadPool::global().parallel_for(0, N, kGrain, [&](int64_t b, int64_t e) {
    for (int64_t i = b; i < e; ++i) {
      real w[3], n;
      const bool ok = prior_terms(x + 3 * i, a.s, w, n);
      for (int k = 0; k < 3; ++k) o[3 * i + k] = ok ? -w[k] / n : real(0);
    }
  });
  return out;
}

Dual dual_ellipsoid_prior(const Dual& q, const EllipsoidPrior& pr) {
  check_points("dual_ellipsoid_prior", q.value);
  const Shape& ts = q.tangent.shape();
  PONY_CHECK(ts.ndim == 3 && ts[0] == q.value.shape()[0] && ts[2] == 3, "dual_ellipsoid_prior: tangent ", ts.str(),
             " vs value ", q.value.shape().str(), ": expected [N,K,3]");
  Var value = ellipsoid_prior(q.value, pr);
  Var grad = unsqueeze(ellipsoid_prior_gradient(q.value, pr), 1);  // [N,1,3]
  return {value, sum(mul(q.tangent, grad), {-1}, true)};            // [N,K,1]
}

Tensor eikonal_points(Rng& rng, const Tensor& mesh, const EikonalSampling& s) {
  PONY_CHECK(s.random_points >= 0 && s.surface_points >= 0, "eikonal_points: negative point counts");
  PONY_CHECK(mesh.numel() == 0 || (mesh.ndim() == 2 && mesh.shape()[1] == 3), "eikonal_points: mesh vertices ",
             mesh.shape().str(), ", expected [V,3] or empty");
  const int64_t V = mesh.numel() / 3;
  const int64_t nr = s.random_points, ns = std::min<int64_t>(s.surface_points, V);
  Tensor out(Shape{nr + ns, 3});
  for (int64_t i = 0; i < nr; ++i)
    for (int k = 0; k < 3; ++k) {
      double v = rng.uniform(-double(s.extent), double(s.extent));
      if (s.jitter_random_points) v += rng.uniform(-double(s.jitter), double(s.jitter));
      out[3 * i + k] = real(v);
    }
  // A partial Fisher-Yates shuffle picks ns distinct vertices.
  std::vector<int64_t> idx(static_cast<size_t>(V));
  std::iota(idx.begin(), idx.end(), int64_t(0));
  for (int64_t i = 0; i < ns; ++i) {
    const int64_t j = i + int64_t(rng.next_u64() % uint64_t(V - i));
    std::swap(idx[size_t(i)], idx[size_t(j)]);
    for (int k = 0; k < 3; ++k)
      out[3 * (nr + i) + k] = real(double(mesh[3 * idx[size_t(i)] + k]) + rng.uniform(-double(s.jitter), double(s.jitter)));
  }
  return out;
}

PONY_NS_END
