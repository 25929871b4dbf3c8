// image_cases.cpp: gradient checks of the image side (encoder, appearance fields, renderer), with
// small widths, two views and 12x12 or 16x16 images; every weight is a checked input.
//
// Kinks: inputs are drawn from a seed, the case runs once, and the inputs are re-drawn (next seed)
// until every kinked pre-activation on the tape (relu, leaky_relu, abs, fused linear+ReLU) lies at
// least kMargin from its kink. The render cases add the scene's own conditions: the rgb/feature
// case holds the geometry constant (faces, normal flips and bends cannot change) and keeps
// max(0, <l, n>) clear at every pixel for the drawn light weights; the silhouette case, whose
// vertices move, keeps every pixel centre 5e-4 NDC from the distance seams (render/cases'
// soft_margin, repeated here as it is private to that file) and uses a tiny cull eps.
#include <algorithm>
#include <cmath>
#include <functional>
#include <limits>
#include <memory>
#include <string>
#include <vector>

#include "autodiff/cases/cases.h"
#include "autodiff/ops.h"
#include "core/model/appearance.h"
#include "core/model/cases/model_cases.h"
#include "core/model/encoder.h"
#include "core/model/renderer.h"
#include "nn/fused_linear.h"
#include "render/camera.h"
#include "render/interpolate.h"
#include "render/rasterize.h"
#include "render/shading.h"
#include "render/test_meshes.h"
#include "nn/cases/kink_distance.h"

PONY_NS_BEGIN

namespace {

constexpr double kMargin = 2e-3;        // kinked pre-activations
// NDC. The silhouette scene sits at distance ~12, where the largest finite-difference step (2e-4
// world units) moves a vertex ~8e-5 NDC: 5e-4 keeps a factor of 6.
constexpr double kSoftMargin = 5e-4;
constexpr double kShadeMargin = 1e-3;   // shading kinks

using Maker = std::function<std::vector<Tensor>(const std::string& seed)>;
using ExtraMargin = std::function<double(const std::vector<Tensor>& inputs)>;

// A module case: data inputs (make_data) then every parameter of `store` as a perturbed copy, all
// checked unless data_diff says otherwise; redrawn until the kinks are clear.
void add_module_case(GradcheckRegistry& r, const std::string& name, std::shared_ptr<ParamStore> store,
                     const Maker& make_data, std::vector<bool> data_diff,
                     std::function<Var(const ParamVars&, std::span<const Var>)> f, bool scan_abs = true,
                     ExtraMargin extra = {}) {
  store->finalize();
  const size_t nd = make_data(name).size();
  if (data_diff.empty()) data_diff.assign(nd, true);
  std::vector<bool> diff = data_diff;
  diff.resize(nd + store->size(), true);
  auto make = [store, make_data](const std::string& seed) {
    std::vector<Tensor> d = make_data(seed);
    int k = 1000;
    for (const Param& p : *store) {
      Tensor v = p.value_tensor();
      const Tensor n = case_randn(seed, k++, p.shape(), 0.2);
      for (int64_t i = 0; i < v.numel(); ++i) v[i] += n[i];
      d.push_back(std::move(v));
    }
    return d;
  };
  GradcheckFn fn = [store, f, nd](Tape& t, std::span<const Var> in) {
    const ParamVars pv(t, *store, in.subspan(nd));
    return f(pv, in.first(nd));
  };
  std::vector<Tensor> inputs;
  for (int attempt = 0;; ++attempt) {
    PONY_CHECK(attempt < 300, "image cases: no inputs clear of the kinks for ", name);
    inputs = make(attempt ? name + "#" + std::to_string(attempt) : name);
    Tape t;
    std::vector<Var> vs;
    for (const Tensor& x : inputs) vs.push_back(t.input(x, true));
    fn(t, vs);
    if (kink_distance(t, KinkScan{scan_abs, false, true, false}) >= kMargin && (!extra || extra(inputs) >= kShadeMargin)) break;
  }
  r.push_back({name, std::move(inputs), std::move(diff), std::move(fn)});
}

// ---- scenes (as render/cases/render_cases.cpp) ----

struct Pose {
  double yaw, pitch, dist, tx, ty;
};

Tensor w2c_of(const std::vector<Pose>& poses) {
  Tensor m(Shape{int64_t(poses.size()), 4, 4});
  for (size_t v = 0; v < poses.size(); ++v) {
    const Pose& p = poses[v];
    const double cy = std::cos(p.yaw), sy = std::sin(p.yaw), cp = std::cos(p.pitch), sp = std::sin(p.pitch);
    const double R[9] = {cy, 0, sy, sp * sy, cp, -sp * cy, -cp * sy, sp, cp * cy};  // Rx(pitch) Ry(yaw)
    real* w = m.data() + v * 16;
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 3; ++j) w[i * 4 + j] = real(R[i * 3 + j]);
    w[3] = real(p.tx), w[7] = real(p.ty), w[11] = real(-p.dist), w[15] = 1;
  }
  return m;
}

Tensor mvps_of(const Tensor& w2c) {
  const Tensor P = perspective_matrix(Perspective{});
  const int64_t N = w2c.shape()[0];
  Tensor out(Shape{N, 4, 4});
  for (int64_t v = 0; v < N; ++v)
    for (int i = 0; i < 4; ++i)
      for (int j = 0; j < 4; ++j) {
        double s = 0;
        for (int k = 0; k < 4; ++k) s += double(P[i * 4 + k]) * double(w2c[v * 16 + k * 4 + j]);
        out[v * 16 + i * 4 + j] = real(s);
      }
  return out;
}

// Screen positions (pixels or NDC) of the shared vertices [V,3] in view n.
void project(const Tensor& verts, const Tensor& mvp, int64_t n, int W, int H, bool ndc, std::vector<double>& X,
             std::vector<double>& Y, std::vector<double>& Z) {
  const int64_t V = verts.shape()[0];
  X.resize(size_t(V)), Y.resize(size_t(V)), Z.resize(size_t(V));
  for (int64_t i = 0; i < V; ++i) {
    const real* p = verts.data() + i * 3;
    double c[4];
    for (int r = 0; r < 4; ++r) {
      const real* M = mvp.data() + n * 16 + r * 4;
      c[r] = double(M[0]) * p[0] + double(M[1]) * p[1] + double(M[2]) * p[2] + double(M[3]);
    }
    X[size_t(i)] = ndc ? c[0] / c[3] : (c[0] / c[3] + 1) * 0.5 * W;
    Y[size_t(i)] = ndc ? c[1] / c[3] : (c[1] / c[3] + 1) * 0.5 * H;
    Z[size_t(i)] = c[2] / c[3];
  }
}

// Clearance (NDC) of every pixel centre from the soft silhouette's distance seams.
double soft_margin(const Tensor& verts, const std::vector<int32_t>& faces, const Tensor& mvp, int W, int H,
                   double sigma) {
  const int64_t F = int64_t(faces.size() / 3);
  double margin = std::numeric_limits<double>::infinity();
  std::vector<double> X, Y, Z;
  for (int64_t n = 0; n < mvp.shape()[0]; ++n) {
    project(verts, mvp, n, W, H, true, X, Y, Z);
    for (int y = 0; y < H; ++y)
      for (int x = 0; x < W; ++x) {
        const double px = pixel_center_ndc(x, W), py = pixel_center_ndc(y, H);
        for (int64_t f = 0; f < F; ++f) {
          double d[3], cr[3], along[3];
          for (int k = 0; k < 3; ++k) {
            const size_t a = size_t(faces[size_t(f * 3 + k)]), b = size_t(faces[size_t(f * 3 + (k + 1) % 3)]);
            const double ex = X[b] - X[a], ey = Y[b] - Y[a], ax = px - X[a], ay = py - Y[a];
            const double len = std::hypot(ex, ey), tu = (ax * ex + ay * ey) / (len * len), t = std::clamp(tu, 0.0, 1.0);
            d[k] = std::hypot(ax - t * ex, ay - t * ey);
            cr[k] = ex * ay - ey * ax;
            along[k] = std::min(std::abs(tu), std::abs(tu - 1)) * len;
          }
          const int k0 = int(std::min_element(d, d + 3) - d);
          const bool inside = (cr[0] > 0 && cr[1] > 0 && cr[2] > 0) || (cr[0] < 0 && cr[1] < 0 && cr[2] < 0);
          if (!inside && d[k0] * d[k0] / sigma > 9) continue;
          margin = std::min(margin, d[k0]);
          if (!inside) {
            margin = std::min(margin, along[k0]);
            continue;
          }
          double s[3] = {d[0], d[1], d[2]};
          std::sort(s, s + 3);
          margin = std::min(margin, s[1] - s[0]);
        }
      }
  }
  return margin;
}

// The per-pixel camera-space shading normals of a scene (after the two-sided flip and the bend,
// as render/shading.h), to keep max(0, <l, n>) clear of its kink.
struct ShadingGeometry {
  std::vector<double> normal;    // [P,3] camera space, unit
  std::vector<int> view;         // [P]
};

ShadingGeometry shading_geometry(const Tensor& posed, const std::vector<int32_t>& faces, const Tensor& w2c, int S) {
  Tape t;
  NoGradGuard ng;
  Var p = t.constant(posed), w = t.constant(w2c);
  Var rast = rasterize(project_vertices(p, camera_mvp(w, Perspective{})), faces, {S, S, 1});
  const PixelList pl = covered_pixels(rast);
  const Tensor pos = interpolate_pixels(p, rast, faces, pl).value();
  const Tensor ng_ = gather_face_values(face_normals(p, faces), rast, pl).value();
  const Tensor ns_ = interpolate_pixels(vertex_normals(p, faces), rast, faces, pl).value();
  ShadingGeometry g;
  for (int v = 0; v < pl.views; ++v)
    for (int64_t i = pl.view_offsets[size_t(v)]; i < pl.view_offsets[size_t(v) + 1]; ++i) {
      const real* W = w2c.data() + v * 16;
      double cam[3], vv[3], a[3], b[3];
      for (int k = 0; k < 3; ++k) cam[k] = -(W[0 + k] * W[3] + W[4 + k] * W[7] + W[8 + k] * W[11]);  // -R^T t
      auto unit = [](double* x) {
        const double l = std::sqrt(x[0] * x[0] + x[1] * x[1] + x[2] * x[2]);
        for (int k = 0; k < 3; ++k) x[k] /= l;
      };
      for (int k = 0; k < 3; ++k) vv[k] = cam[k] - pos[i * 3 + k], a[k] = ng_[i * 3 + k], b[k] = ns_[i * 3 + k];
      unit(vv), unit(a), unit(b);
      if (vv[0] * a[0] + vv[1] * a[1] + vv[2] * a[2] < 0)
        for (int k = 0; k < 3; ++k) a[k] = -a[k], b[k] = -b[k];
      const double tc = std::clamp((vv[0] * b[0] + vv[1] * b[1] + vv[2] * b[2]) / 0.1, 0.0, 1.0);
      double n[3], nc[3];
      for (int k = 0; k < 3; ++k) n[k] = a[k] + tc * (b[k] - a[k]);
      for (int r = 0; r < 3; ++r) nc[r] = W[r * 4] * n[0] + W[r * 4 + 1] * n[1] + W[r * 4 + 2] * n[2];
      unit(nc);
      for (int k = 0; k < 3; ++k) g.normal.push_back(nc[k]);
      g.view.push_back(v);
    }
  return g;
}

// Jitters the poses (seeded) until the silhouette scene has its margin.
std::vector<Pose> with_margin(const std::string& name, const Tensor& verts, const std::vector<int32_t>& faces,
                              std::vector<Pose> poses, int S, double soft_sigma) {
  Rng rng(std::hash<std::string>{}(name));
  for (int attempt = 0; attempt < 500; ++attempt) {
    const Tensor w2c = w2c_of(poses);
    if (soft_margin(verts, faces, mvps_of(w2c), S, S, soft_sigma) >= kSoftMargin) return poses;
    for (Pose& p : poses) {
      p.yaw += rng.uniform(-0.05, 0.05);
      p.pitch += rng.uniform(-0.05, 0.05);
      p.tx += rng.uniform(-0.02, 0.02);
    }
  }
  throw Error("image cases: no pose with a silhouette margin for " + name);
}

AppearanceOptions tiny_appearance() {
  AppearanceOptions o;
  o.texture = {8, 2, 2, true};
  o.feature_field = {8, 2, 2, false};
  o.light_layers = 2;
  o.feature_dim = 4;
  o.feature_channels = 4;
  return o;
}

std::vector<Tensor> randn_list(const std::string& seed, std::vector<Shape> shapes, double stddev = 1) {
  std::vector<Tensor> v;
  for (size_t i = 0; i < shapes.size(); ++i) v.push_back(case_randn(seed, int(i), shapes[i], stddev));
  return v;
}

void add_encoder_cases(GradcheckRegistry& r) {
  config::EncoderConfig c;
  c.kind = "conv", c.feature_dim = 4, c.token_dim = 4, c.token_grid = 8, c.conv_width = 4;
  auto store = std::make_shared<ParamStore>();
  Rng rng(21);
  auto enc = std::make_shared<Encoder>(*store, c, 16, false, rng);
  const std::string name = "image/encoder/conv[2,16,16,3+16]";
  FrameBatch b;
  b.B = 1, b.T = 2, b.H = 16, b.W = 16;
  b.rgb = case_uniform(name, 100, Shape{2, 16, 16, 3}, 0, 1);
  b.feat = case_uniform(name, 101, Shape{2, 16, 16, 16}, 0, 1);
  add_module_case(r, name, store, [](const std::string&) { return std::vector<Tensor>{}; }, {},
                  [enc, b](const ParamVars& pv, std::span<const Var>) {
                    const EncoderOutput o = encode(pv, *enc, b);
                    return concat({o.feat_out, o.feat_key, o.pose_raw, reshape(o.tokens, {2, -1})}, 1);
                  });
  // The mirror-equivariant pose: the stem and the pose head also run on the mirrored frames.
  auto mstore = std::make_shared<ParamStore>();
  auto menc = std::make_shared<Encoder>(*mstore, c, 16, false, rng, /*mirror_pose=*/true);
  add_module_case(r, "image/encoder/conv_mirror_pose[2,16,16,3+16]", mstore,
                  [](const std::string&) { return std::vector<Tensor>{}; }, {},
                  [menc, b](const ParamVars& pv, std::span<const Var>) { return encode(pv, *menc, b).pose_raw; });
  // The DINO kind: heads on given token maps (the tokens are checked inputs too).
  config::EncoderConfig d = c;
  d.kind = "dino";
  auto dstore = std::make_shared<ParamStore>();
  auto denc = std::make_shared<Encoder>(*dstore, d, 16, true, rng);
  add_module_case(r, "image/encoder/dino[2,8,8,2x4]", dstore,
                  [](const std::string& s) { return randn_list(s, {Shape{2, 8, 8, 8}}); }, {false},
                  [denc](const ParamVars& pv, std::span<const Var> in) {
                    FrameBatch fb;
                    fb.B = 2, fb.T = 1, fb.H = 16, fb.W = 16;
                    fb.tokens = in[0].value();
                    const EncoderOutput o = encode(pv, *denc, fb);
                    return concat({o.feat_out, o.feat_key, o.pose_raw}, 1);
                  });
}

void add_appearance_cases(GradcheckRegistry& r) {
  auto make_app = [](std::shared_ptr<ParamStore>& store) {
    store = std::make_shared<ParamStore>();
    Rng rng(31);
    return std::make_shared<Appearance>(*store, tiny_appearance(), rng);
  };
  std::shared_ptr<ParamStore> s1, s2, s3;
  auto a1 = make_app(s1), a2 = make_app(s2), a3 = make_app(s3);
  add_module_case(r, "image/texture[6,3]x[6,4]", s1,
                  [](const std::string& s) { return randn_list(s, {Shape{6, 3}, Shape{6, 4}}); }, {},
                  [a1](const ParamVars& pv, std::span<const Var> in) { return a1->albedo(pv, in[0], in[1]); });
  add_module_case(r, "image/feature_field[6,3]", s2, [](const std::string& s) { return randn_list(s, {Shape{6, 3}}); },
                  {}, [a2](const ParamVars& pv, std::span<const Var> in) { return a2->features(pv, in[0]); });
  add_module_case(r, "image/light[3,4]", s3, [](const std::string& s) { return randn_list(s, {Shape{3, 4}}); }, {},
                  [a3](const ParamVars& pv, std::span<const Var> in) { return a3->light(pv, in[0]); });
}

void add_render_cases(GradcheckRegistry& r) {
  const TriMesh m = make_icosphere(0, 0.9);
  const int S = 16;
  const int64_t V = m.vertices.shape()[0];
  auto faces = std::make_shared<std::vector<int32_t>>(m.faces);
  auto repeat = [&](const Tensor& v) {
    Tensor out(Shape{2, V, 3});
    for (int n = 0; n < 2; ++n) std::copy(v.data(), v.data() + V * 3, out.data() + n * V * 3);
    return out;
  };
  const std::vector<Pose> poses0 = {{0.3, 0.2, 6.5, 0.05, -0.05}, {2.0, -0.3, 6.0, -0.1, 0.1}};
  // The canonical (base) mesh differs from the posed one, as after deformation and skinning.
  Tensor base = m.vertices;
  for (int64_t i = 0; i < V; ++i) base[i * 3] = real(base[i * 3] * 1.3 + 0.2), base[i * 3 + 1] *= real(0.8);

  {  // rgb and features w.r.t. feat_out and every appearance weight; a small disc (~25 pixels per
     // view) so that the few hundred ReLU inputs can all keep clear of their kinks
    const std::string name = "image/render/rgb_feat/ico20/2v12x12";
    const int S = 12;
    const std::vector<Pose> poses0 = {{0.3, 0.2, 9.0, 0.05, -0.05}, {2.0, -0.3, 8.5, -0.1, 0.1}};
    // The geometry is constant here, so faces and the flip / bend of the normals cannot change;
    // only max(0, <l, n>) moves with the weights.
    const Tensor w2c = w2c_of(poses0), posed = repeat(m.vertices);
    auto geom = std::make_shared<ShadingGeometry>(shading_geometry(posed, m.faces, w2c, S));
    auto store = std::make_shared<ParamStore>();
    Rng rng(41);
    auto app = std::make_shared<Appearance>(*store, tiny_appearance(), rng);
    config::RenderConfig cfg;
    cfg.image_size = S;
    auto fn = [app, faces, posed, base, w2c, cfg](const ParamVars& pv, std::span<const Var> in) {
      Tape& t = pv.tape();
      const BaseMesh mesh{t.constant(base), *faces};
      const RenderOutput o = render(pv, *app, t.constant(posed), mesh, t.constant(w2c), in[0], cfg);
      return concat({reshape(o.rgb, {2, -1}), reshape(o.feat, {2, -1})}, 1);
    };
    // max(0, <l, n>) per pixel, for the light the drawn inputs give.
    ExtraMargin light_margin = [app, store, geom](const std::vector<Tensor>& inputs) {
      Tape t;
      std::vector<Var> vs;
      for (const Tensor& x : inputs) vs.push_back(t.constant(x));
      const ParamVars pv(t, *store, std::span<const Var>(vs).subspan(1));
      const Tensor L = app->light(pv, vs[0]).value();
      double m = std::numeric_limits<double>::infinity();
      for (size_t i = 0; i < geom->view.size(); ++i) {
        const real* l = L.data() + geom->view[i] * 5;
        m = std::min(m, std::abs(l[0] * geom->normal[i * 3] + l[1] * geom->normal[i * 3 + 1] +
                                 l[2] * geom->normal[i * 3 + 2]));
      }
      return m;
    };
    add_module_case(r, name, store, [](const std::string& s) { return randn_list(s, {Shape{2, 4}}); }, {}, fn,
                    /*scan_abs=*/false, light_margin);
  }
  {  // the soft mask w.r.t. the posed vertices
    const std::string name = "image/render/mask/ico20/2v16x16";
    const double sigma = 2e-3;
    // A small disc (radius ~3 px): every pixel near it must keep clear of the distance seams.
    const std::vector<Pose> far = {{0.3, 0.2, 12.0, 0.05, -0.05}, {2.0, -0.3, 11.0, -0.1, 0.1}};
    const std::vector<Pose> poses = with_margin(name, m.vertices, m.faces, far, S, sigma);
    const Tensor w2c = w2c_of(poses);
    auto store = std::make_shared<ParamStore>();
    Rng rng(42);
    auto app = std::make_shared<Appearance>(*store, tiny_appearance(), rng);
    store->finalize();
    config::RenderConfig cfg;
    cfg.image_size = S;
    cfg.soft_sigma = sigma;
    const Tensor feat = case_randn(name, 5, Shape{2, 4});
    r.push_back({name, {repeat(m.vertices)}, {}, [store, app, faces, base, w2c, feat, cfg](Tape& t, std::span<const Var> in) {
                   const BaseMesh mesh{t.constant(base), *faces};
                   RenderExtras extras;
                   extras.silhouette_eps = 1e-15;
                   return render(t, *app, in[0], mesh, t.constant(w2c), t.constant(feat), cfg, {}, extras).mask;
                 }});
  }
}

}  // namespace

void add_image_cases(GradcheckRegistry& r) {
  add_encoder_cases(r);
  add_appearance_cases(r);
  add_render_cases(r);
}

PONY_NS_END
