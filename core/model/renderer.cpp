// renderer.cpp: deferred rendering over covered pixels; see renderer.h.
#include "core/model/renderer.h"

#include <algorithm>
#include <cmath>
#include <string>

#include "autodiff/ops.h"
#include "autodiff/profile.h"
#include "render/interpolate.h"
#include "render/rasterize.h"
#include "render/shading.h"
#include "render/silhouette.h"

PONY_NS_BEGIN

namespace {

// The view of every covered pixel, as an index Var [P] (for index_select of per-view rows).
Var pixel_views(Tape& t, const PixelList& pixels) {
  Tensor idx(Shape{pixels.size()});
  for (int v = 0; v < pixels.views; ++v)
    for (int64_t i = pixels.view_offsets[size_t(v)]; i < pixels.view_offsets[size_t(v) + 1]; ++i) idx[i] = real(v);
  return t.constant(idx);
}

// Rotation [N,3,3] and camera position -R^T t [N,3] of w2c [N,4,4].
void camera_of(Var w2c, Var& rotation, Var& campos) {
  const int64_t N = w2c.shape()[0];
  Var top = slice(w2c, 1, 0, 3);
  rotation = slice(top, 2, 0, 3);
  campos = reshape(neg(matmul(rotation, slice(top, 2, 3, 4), true, false)), {N, 3});
}

// Supersampled [N,S*s,S*s,C] -> [N,S,S,C] by an s x s mean.
Var average_pool(Var image, int s) {
  if (s == 1) return image;
  const Shape& sh = image.shape();
  const int64_t N = sh[0], H = sh[1] / s, W = sh[2] / s, C = sh[3];
  return mean(reshape(image, Shape{N, H, s, W, s, C}), {2, 4});
}

void check_inputs(Var posed, std::span<const int32_t> faces, Var w2c, const char* who) {
  PONY_CHECK(posed.valid() && posed.ndim() == 3 && posed.shape()[2] == 3, who, ": posed vertices ",
             posed.valid() ? posed.shape().str() : std::string("(empty)"), ", expected [N,V,3]");
  const int64_t N = posed.shape()[0], V = posed.shape()[1];
  PONY_CHECK(w2c.valid() && w2c.ndim() == 3 && w2c.shape()[0] == N && w2c.shape()[1] == 4 && w2c.shape()[2] == 4, who,
             ": w2c ", w2c.valid() ? w2c.shape().str() : std::string("(empty)"), ", expected [", N, ",4,4]");
  PONY_CHECK(faces.size() % 3 == 0 && !faces.empty(), who, ": faces must be a non-empty [F,3] list, got ",
             faces.size(), " indices");
  for (size_t i = 0; i < faces.size(); ++i)
    PONY_CHECK(faces[i] >= 0 && faces[i] < V, who, ": face ", i / 3, " uses vertex ", faces[i], ", the mesh has ", V);
}

}  // namespace

RenderOutput render(const ParamVars& pv, const Appearance& appearance, Var posed, const BaseMesh& base, Var w2c,
                    Var feat_out, const config::RenderConfig& cfg, const Perspective& perspective,
                    const RenderExtras& extras) {
  const std::span<const int32_t> faces(base.faces);
  check_inputs(posed, faces, w2c, "render");
  const int64_t N = posed.shape()[0], V = posed.shape()[1];
  PONY_CHECK(base.vertices.valid() && base.vertices.ndim() == 2 && base.vertices.shape()[0] == V &&
                 base.vertices.shape()[1] == 3,
             "render: base mesh vertices ", base.vertices.valid() ? base.vertices.shape().str() : std::string("(empty)"),
             ", expected [", V, ",3] like the posed meshes");
  PONY_CHECK(feat_out.valid() && feat_out.ndim() == 2 && feat_out.shape()[0] == N, "render: feat_out ",
             feat_out.valid() ? feat_out.shape().str() : std::string("(empty)"), ", expected [", N, ",F]");
  PONY_CHECK(cfg.image_size >= 1 && cfg.spp >= 1 && cfg.spp <= 8, "render: image_size ", cfg.image_size, " and spp ",
             cfg.spp, " (1..8) out of range");
  PONY_CHECK(cfg.mask == "soft" || cfg.mask == "antialias", "render: mask '", cfg.mask, "', expected soft or antialias");
  PONY_CHECK(cfg.mask != "antialias", "render: mask 'antialias' needs the antialias op, which does not exist yet; ",
             "use render.mask = \"soft\"");
  PONY_CHECK(cfg.soft_sigma > 0, "render: soft_sigma must be positive, got ", cfg.soft_sigma);
  Tape& t = pv.tape();
  const int S = cfg.image_size, s = cfg.spp;

  // Step-profile parts (autodiff/profile.h): rasterization and G-buffer reads vs the shading MLPs.
  profile::PartScope part(profile::Part::kRaster);
  Var clip = project_vertices(posed, camera_mvp(w2c, perspective));
  Var rast = rasterize(clip, faces, RasterOptions{S * s, S * s, 1, RasterBackend::kAuto});
  const PixelList pixels = covered_pixels(rast);
  RenderOutput out;
  out.mask = soft_silhouette(clip, faces, SilhouetteOptions{S, S, cfg.soft_sigma, extras.silhouette_eps, RasterBackend::kAuto});
  const int64_t C = appearance.options().feature_channels;
  if (pixels.size() == 0) {  // nothing in view: black images (the mask still has its soft tails)
    out.rgb = t.constant(Tensor(Shape{N, S, S, 3}));
    out.feat = t.constant(Tensor(Shape{N, S, S, C}));
    return out;
  }

  Var canonical = interpolate_pixels(base.vertices, rast, faces, pixels);           // [P,3]
  Var point_feat = index_select(feat_out, 0, pixel_views(t, pixels));               // [P,F]
  Var rotation, campos;
  camera_of(w2c, rotation, campos);
  Var pos = interpolate_pixels(posed, rast, faces, pixels);
  Var n_geom = gather_face_values(face_normals(posed, faces), rast, pixels);
  Var n_smooth = interpolate_pixels(vertex_normals(posed, faces), rast, faces, pixels);

  part.switch_to(profile::Part::kShading);
  Var albedo = appearance.albedo(pv, canonical, point_feat);                        // [P,3]
  Var features = appearance.features(pv, canonical);                                // [P,C]
  Var light = extras.light.valid() ? extras.light : appearance.light(pv, feat_out);
  PONY_CHECK(light.ndim() == 2 && light.shape()[0] == N && light.shape()[1] == 5, "render: light ", light.shape().str(),
             ", expected [", N, ",5]");
  Var shading = shade_diffuse(pos, n_geom, n_smooth, campos, rotation, light, pixels);

  out.rgb = average_pool(scatter_pixels(albedo * shading, pixels), s);
  out.feat = average_pool(scatter_pixels(features, pixels), s);
  return out;
}

Var render_plain(Var posed, std::span<const int32_t> faces, Var w2c, int image_size, const Perspective& perspective) {
  check_inputs(posed, faces, w2c, "render_plain");
  Tape& t = *posed.tape;
  const int64_t N = posed.shape()[0];
  Var clip = project_vertices(posed, camera_mvp(w2c, perspective));
  Var rast = rasterize(clip, faces, RasterOptions{image_size, image_size, 1, RasterBackend::kAuto});
  const PixelList pixels = covered_pixels(rast);
  if (pixels.size() == 0) return t.constant(Tensor(Shape{N, image_size, image_size}));
  Var rotation, campos;
  camera_of(w2c, rotation, campos);
  const double l = 1 / std::sqrt(0.3 * 0.3 + 0.6 * 0.6 + 1.0);
  Tensor light(Shape{N, 5});
  for (int64_t n = 0; n < N; ++n) {
    const real row[5] = {real(0.3 * l), real(0.6 * l), real(l), real(0.25), real(0.75)};
    std::copy(row, row + 5, light.data() + n * 5);
  }
  Var pos = interpolate_pixels(posed, rast, faces, pixels);
  Var n_geom = gather_face_values(face_normals(posed, faces), rast, pixels);
  Var n_smooth = interpolate_pixels(vertex_normals(posed, faces), rast, faces, pixels);
  Var shading = shade_diffuse(pos, n_geom, n_smooth, campos, rotation, t.constant(light), pixels);
  return reshape(scatter_pixels(shading, pixels), {N, image_size, image_size});
}

Tensor side_view_w2c(const Tensor& posed, const Tensor& w2c, double yaw_deg) {
  PONY_CHECK(posed.ndim() == 3 && posed.shape()[2] == 3 && w2c.ndim() == 3 && w2c.shape()[0] == posed.shape()[0] &&
                 w2c.shape()[1] == 4 && w2c.shape()[2] == 4,
             "side_view_w2c: posed ", posed.shape().str(), " and w2c ", w2c.shape().str(), ", expected [N,V,3], [N,4,4]");
  const int64_t N = posed.shape()[0], V = posed.shape()[1];
  const double a = yaw_deg * 3.14159265358979323846 / 180, ca = std::cos(a), sa = std::sin(a);
  Tensor out(w2c.shape());
  for (int64_t n = 0; n < N; ++n) {
    double c[3] = {0, 0, 0};
    for (int64_t v = 0; v < V; ++v)
      for (int k = 0; k < 3; ++k) c[k] += double(posed[(n * V + v) * 3 + k]) / double(std::max<int64_t>(V, 1));
    // M = T(c) Ry(a) T(-c): rotation Ry, translation c - Ry c.
    const double R[3][3] = {{ca, 0, sa}, {0, 1, 0}, {-sa, 0, ca}};
    double M[4][4] = {{0}};
    for (int i = 0; i < 3; ++i) {
      double rc = 0;
      for (int j = 0; j < 3; ++j) M[i][j] = R[i][j], rc += R[i][j] * c[j];
      M[i][3] = c[i] - rc;
    }
    M[3][3] = 1;
    const real* W = w2c.data() + n * 16;
    for (int i = 0; i < 4; ++i)
      for (int j = 0; j < 4; ++j) {
        double sum = 0;
        for (int k = 0; k < 4; ++k) sum += double(W[i * 4 + k]) * M[k][j];
        out[n * 16 + i * 4 + j] = real(sum);
      }
  }
  return out;
}

namespace {
uint8_t to_byte(real v) { return uint8_t(std::lround(std::clamp(double(v), 0.0, 1.0) * 255.0)); }

// [N,S,S,C] (C >= 3, channels 0-2) or [N,S,S] (grey) -> [N,S,S,3] bytes.
std::vector<uint8_t> to_rgb8(const Tensor& x) {
  const bool grey = x.ndim() == 3;
  const int64_t C = grey ? 1 : x.shape()[3], pixels = x.numel() / C;
  std::vector<uint8_t> out(size_t(pixels) * 3);
  for (int64_t p = 0; p < pixels; ++p)
    for (int k = 0; k < 3; ++k) out[size_t(p * 3 + k)] = to_byte(x[p * C + (grey ? 0 : k)]);
  return out;
}
}  // namespace

RenderVis render_vis(const Appearance& appearance, const Tensor& posed, const Tensor& base_vertices,
                     std::span<const int32_t> faces, const Tensor& w2c, const Tensor& feat_out,
                     const config::RenderConfig& config, const Perspective& perspective) {
  PONY_CHECK(appearance.store().finalized(), "render_vis: the parameter store must be finalized");
  Tape tape;
  NoGradGuard no_grad;
  BaseMesh base{tape.constant(base_vertices), std::vector<int32_t>(faces.begin(), faces.end())};
  Var p = tape.constant(posed);
  const RenderOutput r = render(tape, appearance, p, base, tape.constant(w2c), tape.constant(feat_out), config, perspective);
  RenderVis vis;
  vis.frames = int(posed.shape()[0]);
  vis.size = config.image_size;
  vis.rgb = to_rgb8(r.rgb.value());
  vis.mask = to_rgb8(r.mask.value());
  vis.feat = to_rgb8(r.feat.value());
  vis.side = to_rgb8(render_plain(p, faces, tape.constant(side_view_w2c(posed, w2c)), config.image_size, perspective).value());
  return vis;
}

PONY_NS_END
