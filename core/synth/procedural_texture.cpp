// procedural_texture.cpp: coat palette, 3D value noise and the uv-space painter (see
// procedural_texture.h).
#include "core/synth/procedural_texture.h"

#include <algorithm>
#include <cmath>
#include <vector>

#include "autodiff/error.h"

namespace pony::data::procedural {
namespace {

using Rgb = std::array<double, 3>;

struct PaletteEntry {
  const char* name;
  Rgb base, points, belly;
};
// Natural coats: base, points (lower legs, tail), belly.
constexpr PaletteEntry kPalette[] = {
    {"bay", {118, 70, 38}, {32, 25, 21}, {150, 100, 62}},
    {"chestnut", {150, 78, 38}, {118, 58, 30}, {176, 110, 66}},
    {"brown", {72, 46, 30}, {28, 22, 19}, {98, 68, 46}},
    {"black", {34, 31, 30}, {22, 20, 19}, {48, 44, 42}},
    {"grey", {162, 160, 154}, {92, 90, 86}, {192, 190, 184}},
    {"white", {224, 217, 202}, {196, 186, 170}, {234, 230, 218}},
    {"dun", {186, 152, 102}, {52, 42, 32}, {206, 182, 138}},
    {"palomino", {212, 170, 96}, {196, 156, 96}, {230, 202, 144}},
    {"tawny", {162, 106, 60}, {108, 78, 54}, {226, 212, 188}},
    {"roan", {132, 102, 96}, {40, 31, 29}, {152, 122, 112}},
};

double smoothstep(double e0, double e1, double x) {
  const double t = std::clamp((x - e0) / (e1 - e0), 0.0, 1.0);
  return t * t * (3 - 2 * t);
}

Rgb mix(const Rgb& a, const Rgb& b, double t) {
  return {a[0] + (b[0] - a[0]) * t, a[1] + (b[1] - a[1]) * t, a[2] + (b[2] - a[2]) * t};
}

// Value noise on the integer lattice, smooth-interpolated; values in [0, 1).
class Noise3 {
 public:
  explicit Noise3(uint64_t seed) : seed_(seed) {}
  double operator()(double x, double y, double z) const {
    const double fx = std::floor(x), fy = std::floor(y), fz = std::floor(z);
    const int64_t ix = int64_t(fx), iy = int64_t(fy), iz = int64_t(fz);
    const double tx = fade(x - fx), ty = fade(y - fy), tz = fade(z - fz);
    double c[2][2][2];
    for (int a = 0; a < 2; ++a)
      for (int b = 0; b < 2; ++b)
        for (int d = 0; d < 2; ++d) c[a][b][d] = lattice(ix + a, iy + b, iz + d);
    auto lerp = [](double p, double q, double t) { return p + (q - p) * t; };
    const double x00 = lerp(c[0][0][0], c[1][0][0], tx), x10 = lerp(c[0][1][0], c[1][1][0], tx);
    const double x01 = lerp(c[0][0][1], c[1][0][1], tx), x11 = lerp(c[0][1][1], c[1][1][1], tx);
    return lerp(lerp(x00, x10, ty), lerp(x01, x11, ty), tz);
  }
  double fbm(double x, double y, double z, int octaves) const {
    double sum = 0, amp = 1, norm = 0;
    for (int o = 0; o < octaves; ++o) {
      sum += amp * (*this)(x + 17.3 * o, y - 9.1 * o, z + 4.7 * o);
      norm += amp;
      amp *= 0.5, x *= 2.03, y *= 2.03, z *= 2.03;
    }
    return sum / norm;
  }

 private:
  static double fade(double t) { return t * t * t * (t * (t * 6 - 15) + 10); }
  double lattice(int64_t x, int64_t y, int64_t z) const {
    uint64_t h = seed_ ^ (uint64_t(x) * 0x9E3779B97F4A7C15ull) ^ (uint64_t(y) * 0xC2B2AE3D27D4EB4Full) ^
                 (uint64_t(z) * 0x165667B19E3779F9ull);
    h ^= h >> 33, h *= 0xFF51AFD7ED558CCDull, h ^= h >> 33, h *= 0xC4CEB9FE1A85EC53ull, h ^= h >> 33;
    return double(h >> 11) * (1.0 / 9007199254740992.0);
  }
  uint64_t seed_;
};

Rgb coat_colour(const Vec3& p, PartKind kind, const CoatStyle& st, const CoatGeometry& g, const Noise3& noise) {
  const double L = g.body_length, h = g.leg_height;
  const Vec3 q{std::fabs(p[0]) / L, p[1] / L, p[2] / L};  // blind to left/right
  const bool leg = kind == PartKind::kFrontLeg || kind == PartKind::kBackLeg;
  Rgb c = st.base;
  if (kind == PartKind::kTorso || kind == PartKind::kNeck || kind == PartKind::kHead)
    c = mix(c, st.belly, smoothstep(g.belly_y + g.belly_band, g.belly_y - g.belly_band, p[1]));

  // The pattern covers the body and upper legs (patches run everywhere).
  const double f = st.pattern_frequency;
  double mark = 0;
  switch (st.pattern) {
    case CoatPattern::kPlain: break;
    case CoatPattern::kSpots: {
      const double n = noise(q[0] * f, q[1] * f, q[2] * f);
      mark = smoothstep(st.pattern_threshold, st.pattern_threshold + 0.05, n);
      if (leg) mark *= smoothstep(g.points_height, g.points_height + 0.15 * h, p[1]);
      break;
    }
    case CoatPattern::kStripes: {
      const double warp = 0.6 * noise.fbm(q[0] * 2, q[1] * 2, q[2] * 2, 2);
      const double s = std::sin(2 * M_PI * (f * (q[2] + 0.35 * q[1]) + warp));
      mark = smoothstep(st.pattern_threshold - 0.08, st.pattern_threshold + 0.08, 0.5 + 0.5 * s);
      if (kind == PartKind::kHead || kind == PartKind::kEar) mark *= 0.6;
      break;
    }
    case CoatPattern::kPatches: {
      const double n = noise.fbm(q[0] * f, q[1] * f, q[2] * f, 3);
      mark = smoothstep(st.pattern_threshold, st.pattern_threshold + 0.03, n);
      break;
    }
  }
  c = mix(c, st.mark, mark);

  if (leg) {
    const bool socks = kind == PartKind::kFrontLeg ? st.socks_front : st.socks_back;
    const Rgb low = socks ? Rgb{232, 226, 214} : st.points;
    c = mix(c, low, smoothstep(g.points_height + 0.08 * h, g.points_height - 0.08 * h, p[1]));
    c = mix(c, st.hoof, smoothstep(g.hoof_height + 0.01 * h, g.hoof_height - 0.01 * h, p[1]));
  }
  if (kind == PartKind::kTail) c = mix(c, st.points, 0.65);
  if (kind == PartKind::kEar) c = mix(c, st.points, 0.35);
  if (kind == PartKind::kHead) {
    double dn = 0, de = 0;
    const Vec3 eye{std::fabs(p[0]), p[1], p[2]};
    for (int a = 0; a < 3; ++a) dn += (p[a] - g.nose[a]) * (p[a] - g.nose[a]), de += (eye[a] - g.left_eye[a]) * (eye[a] - g.left_eye[a]);
    c = mix(c, mix(st.points, Rgb{60, 52, 48}, 0.5), 0.6 * smoothstep(1.8 * g.muzzle_radius, 0.8 * g.muzzle_radius, std::sqrt(dn)));
    c = mix(c, Rgb{16, 12, 11}, smoothstep(g.eye_radius, 0.7 * g.eye_radius, std::sqrt(de)));
  }
  const double grain = 1 + st.noise_amount * 2 * (noise.fbm(q[0] * 24 + 50, q[1] * 24, q[2] * 24, 3) - 0.5);
  for (double& v : c) v = std::clamp(v * grain, 0.0, 255.0);
  return c;
}

}  // namespace

CoatStyle draw_coat(Rng& rng) {
  const auto& e = kPalette[rng.index(int(std::size(kPalette)))];
  CoatStyle s;
  s.name = e.name;
  const double shade = rng.uniform(0.88, 1.12);
  for (int k = 0; k < 3; ++k) {
    s.base[k] = std::clamp(e.base[k] * shade, 0.0, 255.0);
    s.points[k] = e.points[k];
    s.belly[k] = std::clamp(e.belly[k] * shade, 0.0, 255.0);
  }
  s.hoof = {46, 40, 36};
  const double r = rng.uniform();
  const double luminance = 0.3 * s.base[0] + 0.59 * s.base[1] + 0.11 * s.base[2];
  if (r < 0.5) {
    s.pattern = CoatPattern::kPlain;
  } else if (r < 0.7) {
    s.pattern = CoatPattern::kSpots;  // dapples / appaloosa: contrasting spots
    s.mark = luminance > 120 ? Rgb{s.base[0] * 0.45, s.base[1] * 0.42, s.base[2] * 0.4} : Rgb{230, 224, 212};
    s.pattern_frequency = rng.uniform(7, 14);
    s.pattern_threshold = rng.uniform(0.66, 0.76);
  } else if (r < 0.82) {
    s.pattern = CoatPattern::kStripes;  // zebra-like bands: dark on light
    s.mark = {28, 24, 22};
    if (luminance < 120) s.base = s.belly = {222, 216, 204};
    s.pattern_frequency = rng.uniform(5, 9);
    s.pattern_threshold = rng.uniform(0.45, 0.6);
  } else {
    s.pattern = CoatPattern::kPatches;  // pinto / cattle: large white or dark patches
    s.mark = luminance > 150 ? Rgb{40, 34, 30} : Rgb{236, 232, 224};
    s.pattern_frequency = rng.uniform(1.5, 3);
    s.pattern_threshold = rng.uniform(0.5, 0.6);
  }
  s.noise_amount = rng.uniform(0.04, 0.12);
  s.socks_front = rng.uniform() < 0.15;
  s.socks_back = rng.uniform() < 0.2;
  s.noise_seed = rng.next_u64();
  return s;
}

cv::Mat paint_coat(const MeshBuilder& mesh, const CoatStyle& style, const CoatGeometry& geometry, int size) {
  PONY_CHECK(size >= 16 && size <= 4096, "procedural coat: texture size must be in [16, 4096], got ", size);
  const Noise3 noise(style.noise_seed);
  std::vector<Rgb> colour(size_t(size) * size);
  std::vector<float> best(size_t(size) * size, -1e30f);  // insideness of the texel's painter
  constexpr float kReach = 0.75f;                         // texels this far outside a triangle still take it

  for (const Part& part : mesh.parts) {
    if (!part.paints) continue;
    const int n = part.segments;
    auto seg_of = [&](int v) { return (v - part.v0 - 1) % n; };
    for (int f = part.f0; f < part.f1; ++f) {
      const int vi[3] = {mesh.faces[3 * size_t(f)], mesh.faces[3 * size_t(f) + 1], mesh.faces[3 * size_t(f) + 2]};
      // The mirrored uvs map both halves of a tube to one rectangle: paint from one half only.
      int lo = n, hi = -1;
      for (int v : vi)
        if (v != part.start_pole() && v != part.end_pole()) lo = std::min(lo, seg_of(v)), hi = std::max(hi, seg_of(v));
      const int seg = (lo == 0 && hi == n - 1) ? n - 1 : lo;
      if (seg >= n / 2) continue;
      double U[3], V[3];
      for (int k = 0; k < 3; ++k) U[k] = mesh.uvs[2 * size_t(vi[k])] * size, V[k] = mesh.uvs[2 * size_t(vi[k]) + 1] * size;
      const double area = (U[1] - U[0]) * (V[2] - V[0]) - (U[2] - U[0]) * (V[1] - V[0]);
      if (std::fabs(area) < 1e-12) continue;
      const int x0 = std::max(0, int(std::floor(std::min({U[0], U[1], U[2]}) - 1)));
      const int x1 = std::min(size - 1, int(std::ceil(std::max({U[0], U[1], U[2]}) + 1)));
      const int y0 = std::max(0, int(std::floor(std::min({V[0], V[1], V[2]}) - 1)));
      const int y1 = std::min(size - 1, int(std::ceil(std::max({V[0], V[1], V[2]}) + 1)));
      for (int y = y0; y <= y1; ++y)
        for (int x = x0; x <= x1; ++x) {
          const double px = x + 0.5, py = y + 0.5;
          double bary[3], dist = 1e30;
          for (int k = 0; k < 3; ++k) {
            const int a = (k + 1) % 3, b = (k + 2) % 3;
            const double e = ((U[b] - U[a]) * (py - V[a]) - (px - U[a]) * (V[b] - V[a])) / area;
            bary[k] = e;
            const double len = std::hypot(U[b] - U[a], V[b] - V[a]);
            dist = std::min(dist, e * std::fabs(area) / std::max(len, 1e-12));  // signed distance to edge, texels
          }
          const size_t t = size_t(y) * size + x;
          if (dist < -kReach || float(dist) <= best[t]) continue;
          double sum = 0;
          for (double& w : bary) w = std::max(0.0, w), sum += w;
          Vec3 p{0, 0, 0};
          for (int k = 0; k < 3; ++k)
            for (int q = 0; q < 3; ++q) p[q] += bary[k] / sum * mesh.positions[3 * size_t(vi[k]) + q];
          best[t] = float(dist);
          colour[t] = coat_colour(p, part.kind, style, geometry, noise);
        }
    }
  }
  // Grow the painted texels into the gaps between rectangles, so filtering never reads black.
  for (int pass = 0; pass < 4; ++pass) {
    std::vector<float> next = best;
    for (int y = 0; y < size; ++y)
      for (int x = 0; x < size; ++x) {
        const size_t t = size_t(y) * size + x;
        if (best[t] > -1e29f) continue;
        Rgb sum{0, 0, 0};
        int count = 0;
        const int dx[4] = {1, -1, 0, 0}, dy[4] = {0, 0, 1, -1};
        for (int k = 0; k < 4; ++k) {
          const int xx = x + dx[k], yy = y + dy[k];
          if (xx < 0 || yy < 0 || xx >= size || yy >= size) continue;
          const size_t s = size_t(yy) * size + xx;
          if (best[s] < -1e29f) continue;
          for (int q = 0; q < 3; ++q) sum[q] += colour[s][q];
          ++count;
        }
        if (count == 0) continue;
        for (int q = 0; q < 3; ++q) colour[t][q] = sum[q] / count;
        next[t] = -1e20f;
      }
    best.swap(next);
  }
  cv::Mat out(size, size, CV_8UC3);
  for (int y = 0; y < size; ++y)
    for (int x = 0; x < size; ++x) {
      const size_t t = size_t(y) * size + x;
      const Rgb& c = best[t] > -1e29f ? colour[t] : style.base;
      auto* px = out.ptr<uint8_t>(y) + 3 * x;
      for (int q = 0; q < 3; ++q) px[q] = uint8_t(std::lround(std::clamp(c[q], 0.0, 255.0)));
    }
  return out;
}

}  // namespace pony::data::procedural
