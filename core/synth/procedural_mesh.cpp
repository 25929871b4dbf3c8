// procedural_mesh.cpp: tubes along planar centrelines with rounded ends, chain skin weights and
// mirrored copies (see procedural_mesh.h).
#include "core/synth/procedural_mesh.h"

#include <algorithm>
#include <cmath>

#include "autodiff/error.h"

namespace pony::data::procedural {
namespace {

constexpr int kSamplesPerSpan = 48;

double catmull_rom(double p0, double p1, double p2, double p3, double t) {
  const double t2 = t * t, t3 = t2 * t;
  return 0.5 * (2 * p1 + (-p0 + p2) * t + (2 * p0 - 5 * p1 + 4 * p2 - p3) * t2 + (-p0 + 3 * p1 - 3 * p2 + p3) * t3);
}

double smoothstep(double t) {
  t = std::clamp(t, 0.0, 1.0);
  return t * t * (3 - 2 * t);
}

// The centreline densely sampled: centre, radii and cumulative arc length per sample.
struct Dense {
  std::vector<Vec3> c;
  std::vector<double> a, b, arc;
};

Dense sample_spline(const std::vector<TubePoint>& pts) {
  const int m = int(pts.size());
  auto at = [&](int i) -> TubePoint {  // phantom end points continue the end spans straight
    if (i < 0) {
      TubePoint p = pts[0];
      for (int k = 0; k < 3; ++k) p.c[k] = 2 * pts[0].c[k] - pts[1].c[k];
      return p;
    }
    if (i >= m) {
      TubePoint p = pts[m - 1];
      for (int k = 0; k < 3; ++k) p.c[k] = 2 * pts[m - 1].c[k] - pts[m - 2].c[k];
      return p;
    }
    return pts[i];
  };
  Dense d;
  for (int s = 0; s + 1 < m; ++s) {
    const TubePoint p0 = at(s - 1), p1 = at(s), p2 = at(s + 1), p3 = at(s + 2);
    const int n = (s + 2 == m) ? kSamplesPerSpan + 1 : kSamplesPerSpan;
    for (int k = 0; k < n; ++k) {
      const double t = double(k) / kSamplesPerSpan;
      Vec3 c;
      for (int q = 0; q < 3; ++q) c[q] = catmull_rom(p0.c[q], p1.c[q], p2.c[q], p3.c[q], t);
      c[0] = pts[0].c[0];  // the plane x = const, exactly
      // Radii may overshoot between control values; keep them near the two neighbours.
      const double a = catmull_rom(p0.a, p1.a, p2.a, p3.a, t), b = catmull_rom(p0.b, p1.b, p2.b, p3.b, t);
      d.c.push_back(c);
      d.a.push_back(std::clamp(a, 0.7 * std::min(p1.a, p2.a), 1.15 * std::max(p1.a, p2.a)));
      d.b.push_back(std::clamp(b, 0.7 * std::min(p1.b, p2.b), 1.15 * std::max(p1.b, p2.b)));
    }
  }
  d.arc.assign(d.c.size(), 0.0);
  for (size_t i = 1; i < d.c.size(); ++i) {
    double l2 = 0;
    for (int q = 0; q < 3; ++q) l2 += (d.c[i][q] - d.c[i - 1][q]) * (d.c[i][q] - d.c[i - 1][q]);
    d.arc[i] = d.arc[i - 1] + std::sqrt(l2);
  }
  return d;
}

// Index i with arc[i] <= s < arc[i+1] and the fraction between them.
std::pair<size_t, double> locate(const std::vector<double>& arc, double s) {
  const auto it = std::upper_bound(arc.begin(), arc.end(), s);
  size_t i = size_t(std::max<std::ptrdiff_t>(0, (it - arc.begin()) - 1));
  i = std::min(i, arc.size() - 2);
  const double span = arc[i + 1] - arc[i];
  return {i, span > 0 ? std::clamp((s - arc[i]) / span, 0.0, 1.0) : 0.0};
}

}  // namespace

int MeshBuilder::add_tube(const TubeSpec& spec, int n) {
  const std::string who = "procedural mesh, part '" + spec.name + "'";
  PONY_CHECK(spec.points.size() >= 2, who, ": needs at least 2 centreline points");
  PONY_CHECK(n >= 6 && n % 2 == 0, who, ": ring segments must be even and >= 6, got ", n);
  PONY_CHECK(spec.rings >= 2, who, ": needs at least 2 rings");
  PONY_CHECK(!spec.bones.empty() && spec.joints.size() + 1 == spec.bones.size(), who,
             ": needs one joint between each pair of chain bones");
  for (const auto& p : spec.points)
    PONY_CHECK(p.c[0] == spec.points[0].c[0] && p.a > 0 && p.b > 0, who,
               ": centreline points must share x and have positive radii");

  const Dense d = sample_spline(spec.points);
  const double length = d.arc.back();
  PONY_CHECK(length > 0 && spec.cap_start > 0 && spec.cap_end > 0 && spec.cap_start + spec.cap_end <= length, who,
             ": caps (", spec.cap_start, " + ", spec.cap_end, ") do not fit the length ", length);

  // Joints as arc positions (nearest centreline sample), with blend half-widths that never overlap.
  std::vector<double> jarc;
  for (const auto& j : spec.joints) {
    size_t best = 0;
    double best_d2 = 1e300;
    for (size_t i = 0; i < d.c.size(); ++i) {
      double d2 = 0;
      for (int q = 0; q < 3; ++q) d2 += (d.c[i][q] - j[q]) * (d.c[i][q] - j[q]);
      if (d2 < best_d2) best_d2 = d2, best = i;
    }
    jarc.push_back(d.arc[best]);
  }
  for (size_t k = 1; k < jarc.size(); ++k)
    PONY_CHECK(jarc[k] > jarc[k - 1], who, ": joints must follow the centreline in order");
  std::vector<double> jw(jarc.size());
  PONY_CHECK(spec.joint_blend.empty() || spec.joint_blend.size() == jarc.size(), who, ": one blend per joint");
  for (size_t k = 0; k < jarc.size(); ++k) {
    // Windows of neighbouring joints share the gap between them; toward a tube end a window may
    // use nearly all of the gap (a wide blend there keeps a strongly rotated joint smooth).
    const bool first = k == 0, last = k + 1 == jarc.size();
    const double before = (first ? 0.95 : 0.45) * (jarc[k] - (first ? 0.0 : jarc[k - 1]));
    const double after = (last ? 0.95 : 0.45) * ((last ? length : jarc[k + 1]) - jarc[k]);
    const double want = spec.joint_blend.empty() ? spec.blend : spec.joint_blend[k];
    jw[k] = std::max(1e-9, std::min({want, before, after}));
  }

  // Rings follow a density that is higher in the rounded ends (which curve fast) and at joints.
  auto density = [&](double s) {
    double r = 1;
    if (s < spec.cap_start) r += 3 * (1 - s / spec.cap_start);
    if (s > length - spec.cap_end) r += 3 * (1 - (length - s) / spec.cap_end);
    for (size_t k = 0; k < jarc.size(); ++k) r += 0.6 * std::exp(-std::pow((s - jarc[k]) / (2 * jw[k] + 1e-9), 2));
    return r;
  };
  std::vector<double> cum(d.arc.size(), 0.0);
  for (size_t i = 1; i < d.arc.size(); ++i)
    cum[i] = cum[i - 1] + 0.5 * (density(d.arc[i - 1]) + density(d.arc[i])) * (d.arc[i] - d.arc[i - 1]);

  Part part;
  part.name = spec.name;
  part.kind = spec.kind;
  part.segments = n;
  part.length = length;
  part.v0 = num_vertices();
  part.f0 = int(faces.size() / 3);
  const int part_index = int(parts.size());

  // Exactly antisymmetric sines, so that midline parts are mirror images of themselves.
  std::vector<double> cs(n), sn(n);
  for (int i = 0; i <= n / 2; ++i) {
    const double t = 2 * M_PI * i / n;
    cs[i] = std::cos(t), sn[i] = i == 0 || i == n / 2 ? 0.0 : std::sin(t);
    if (i > 0 && i < n / 2) cs[n - i] = cs[i], sn[n - i] = -sn[i];
  }

  auto skin = [&](double s, std::array<int, 4>& j, std::array<float, 4>& w) {
    j = {-1, -1, -1, -1};
    w = {0, 0, 0, 0};
    const int count = int(std::upper_bound(jarc.begin(), jarc.end(), s) - jarc.begin());
    for (size_t k = 0; k < jarc.size(); ++k) {
      if (std::fabs(s - jarc[k]) < jw[k]) {
        const float t = float(smoothstep((s - (jarc[k] - jw[k])) / (2 * jw[k])));
        j = {spec.bones[k], spec.bones[k + 1], -1, -1};
        w = {1 - t, t, 0, 0};
        if (w[0] == 0) j = {spec.bones[k + 1], -1, -1, -1}, w = {1, 0, 0, 0};
        else if (w[1] == 0) j = {spec.bones[k], -1, -1, -1}, w = {1, 0, 0, 0};
        return;
      }
    }
    j[0] = spec.bones[size_t(count)];
    w[0] = 1;
  };
  const auto& r = spec.uv_rect;
  auto push_vertex = [&](const Vec3& p, double u, double v, double s) {
    for (double x : p) positions.push_back(x);
    uvs.push_back(r[0] + (r[2] - r[0]) * u);
    uvs.push_back(r[1] + (r[3] - r[1]) * v);
    std::array<int, 4> j;
    std::array<float, 4> w;
    skin(s, j, w);
    joints.push_back(j);
    weights.push_back(w);
    vertex_part.push_back(part_index);
  };

  push_vertex(d.c.front(), 0.5, 0.0, 0.0);
  for (int k = 0; k < spec.rings; ++k) {
    // The ring at quantile (k+1)/(rings+1) of the density.
    const double target = cum.back() * (k + 1) / (spec.rings + 1);
    const auto [ci, cf] = locate(cum, target);
    const double s = d.arc[ci] + cf * (d.arc[ci + 1] - d.arc[ci]);
    const auto [i, f] = locate(d.arc, s);
    Vec3 c;
    for (int q = 0; q < 3; ++q) c[q] = d.c[i][q] + f * (d.c[i + 1][q] - d.c[i][q]);
    c[0] = spec.points[0].c[0];
    double a = d.a[i] + f * (d.a[i + 1] - d.a[i]), b = d.b[i] + f * (d.b[i + 1] - d.b[i]);
    double fac = 1;
    if (s < spec.cap_start) fac = std::min(fac, std::sqrt(std::max(0.0, 1 - std::pow((spec.cap_start - s) / spec.cap_start, 2))));
    if (s > length - spec.cap_end)
      fac = std::min(fac, std::sqrt(std::max(0.0, 1 - std::pow((s - (length - spec.cap_end)) / spec.cap_end, 2))));
    a *= fac, b *= fac;
    const size_t lo = i == 0 ? 0 : i - 1, hi = std::min(d.c.size() - 1, i + 2);
    double ty = d.c[hi][1] - d.c[lo][1], tz = d.c[hi][2] - d.c[lo][2];
    const double tn = std::hypot(ty, tz);
    PONY_CHECK(tn > 0, who, ": degenerate centreline");
    ty /= tn, tz /= tn;
    const Vec3 nrm{0, tz, -ty};  // N; B = (-1, 0, 0)
    for (int seg = 0; seg < n; ++seg) {
      const Vec3 p{c[0] - b * sn[seg], c[1] + a * cs[seg] * nrm[1], c[2] + a * cs[seg] * nrm[2]};
      push_vertex(p, std::fabs(seg - n / 2) / (n / 2), s / length, s);
    }
    part.ring_arc.push_back(s);
  }
  push_vertex(d.c.back(), 0.5, 1.0, length);
  part.v1 = num_vertices();

  auto tri = [&](int a, int b, int c) { faces.push_back(a), faces.push_back(b), faces.push_back(c); };
  for (int seg = 0; seg < n; ++seg) {
    const int nx = (seg + 1) % n;
    tri(part.start_pole(), part.ring_vertex(0, nx), part.ring_vertex(0, seg));
    for (int k = 0; k + 1 < spec.rings; ++k) {
      tri(part.ring_vertex(k, seg), part.ring_vertex(k, nx), part.ring_vertex(k + 1, seg));
      tri(part.ring_vertex(k, nx), part.ring_vertex(k + 1, nx), part.ring_vertex(k + 1, seg));
    }
    tri(part.end_pole(), part.ring_vertex(spec.rings - 1, seg), part.ring_vertex(spec.rings - 1, nx));
  }
  part.f1 = int(faces.size() / 3);
  parts.push_back(part);
  return part_index;
}

int MeshBuilder::add_mirror(int src_index, const std::vector<int>& bone_map, const std::string& name) {
  const Part src = parts.at(size_t(src_index));
  Part part = src;
  part.name = name;
  part.paints = false;
  part.v0 = num_vertices();
  part.f0 = int(faces.size() / 3);
  const int part_index = int(parts.size());
  for (int v = src.v0; v < src.v1; ++v) {
    // Copies first: push_back may reallocate the vector being read.
    const Vec3 p = vertex(v);
    const double u = uvs[2 * size_t(v)], t = uvs[2 * size_t(v) + 1];
    std::array<int, 4> j = joints[size_t(v)];
    const std::array<float, 4> w = weights[size_t(v)];
    for (int& b : j)
      if (b >= 0) b = bone_map.at(size_t(b));
    positions.push_back(-p[0]), positions.push_back(p[1]), positions.push_back(p[2]);
    uvs.push_back(u), uvs.push_back(t);
    joints.push_back(j);
    weights.push_back(w);
    vertex_part.push_back(part_index);
  }
  const int shift = part.v0 - src.v0;
  for (int f = src.f0; f < src.f1; ++f) {
    const int32_t a = faces[3 * size_t(f)], b = faces[3 * size_t(f) + 1], c = faces[3 * size_t(f) + 2];
    faces.push_back(a + shift), faces.push_back(c + shift), faces.push_back(b + shift);
  }
  part.v1 = num_vertices();
  part.f1 = int(faces.size() / 3);
  parts.push_back(part);
  return part_index;
}

}  // namespace pony::data::procedural
