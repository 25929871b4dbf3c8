// animate.cpp: one image -> reconstruction, texture fine-tuning, sampled motion, glb/mp4/PNG
// outputs (see animate.h).
#include "core/infer/animate.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <ctime>
#include <nlohmann/json.hpp>
#include <opencv2/imgproc.hpp>

#include "autodiff/error.h"
#include "autodiff/ops.h"
#include "core/data/dataset_format.h"
#include "core/data/frame_tensors.h"
#include "core/infer/video_writer.h"
#include "core/model/motion_vae.h"
#include "core/model/posing.h"
#include "core/model/renderer.h"
#include "nn/optim.h"
#include "render/camera.h"
#include "render/export_gltf.h"
#include "render/interpolate.h"
#include "render/rasterize.h"
#include "render/shading.h"
#include "render/skinning.h"

namespace pony::infer {

namespace fs = std::filesystem;

namespace {

constexpr double kFeatureBackground = 127.0 / 255.0;  // the stored byte of f = 0, read as byte / 255

// The box's region of m (scaled by sx, sy for images at another resolution); outside m is zero.
cv::Mat crop_region(const cv::Mat& m, const std::array<double, 4>& box, double sx, double sy) {
  const int x0 = int(std::lround(box[0] * sx)), y0 = int(std::lround(box[1] * sy));
  const int w = std::max(1, int(std::lround(box[2] * sx))), h = std::max(1, int(std::lround(box[3] * sy)));
  cv::Mat out = cv::Mat::zeros(h, w, m.type());
  const cv::Rect inside = cv::Rect(x0, y0, w, h) & cv::Rect(0, 0, m.cols, m.rows);
  if (inside.area() > 0) m(inside).copyTo(out(cv::Rect(inside.x - x0, inside.y - y0, inside.width, inside.height)));
  return out;
}

cv::Mat resize_to(const cv::Mat& m, int size) {
  if (m.rows == size && m.cols == size) return m;
  cv::Mat out;
  const bool shrink = m.rows > size || m.cols > size;
  cv::resize(m, out, cv::Size(size, size), 0, 0, shrink ? cv::INTER_AREA : cv::INTER_LINEAR);
  return out;
}

// <prefix>_feat16.png for <prefix>_rgb.<ext>, else <stem>_feat16.png beside the image.
fs::path sibling_features(const fs::path& image) {
  std::string stem = image.stem().string();
  const std::string tag = "_rgb";
  if (stem.size() > tag.size() && stem.compare(stem.size() - tag.size(), tag.size(), tag) == 0)
    stem.resize(stem.size() - tag.size());
  return image.parent_path() / (stem + "_feat16.png");
}

// Rotation [N,3,3] and camera position -R^T t [N,3] of w2c [N,4,4] (as the renderer shades).
void camera_of(Var w2c, Var& rotation, Var& campos) {
  const int64_t N = w2c.shape()[0];
  Var top = slice(w2c, 1, 0, 3);
  rotation = slice(top, 2, 0, 3);
  campos = reshape(neg(matmul(rotation, slice(top, 2, 3, 4), true, false)), {N, 3});
}

Tensor repeat_rows(const Tensor& row, int64_t n) {  // [1,...] -> [n,...]
  Shape s = row.shape();
  s.dims[0] = n;
  Tensor out(s);
  const int64_t per = row.numel();
  for (int64_t i = 0; i < n; ++i) std::copy(row.data(), row.data() + per, out.data() + i * per);
  return out;
}

// The fixed inputs of the fine-tuning loss, one row per pixel covered by the reconstruction and
// inside the frame's mask.
struct TextureTargets {
  Tensor canonical;  // [P,3]
  Tensor features;   // [P,F]
  Tensor shading;    // [P,1]
  Tensor target;     // [P,3]
  int64_t pixels = 0;
};

TextureTargets texture_targets(const train::PonymationModel& model, const ImageReconstruction& r,
                               const FrameBatch& frame) {
  const int S = model.config().render.image_size;
  PONY_CHECK(
      frame.H == S && frame.W == S && frame.mask.numel() == int64_t(S) * S && frame.rgb.numel() == int64_t(S) * S * 3,
      "finetune: the frame must be ", S, "x", S, " with an rgb image and a mask");
  const int64_t V = r.posed.shape()[0];
  const std::vector<int32_t>& faces = r.instance.faces;
  Tape t;
  NoGradGuard ng;
  Var posed = t.constant(r.posed.reshaped(Shape{1, V, 3}));
  Var w2c = t.constant(r.w2c);
  Var clip = project_vertices(posed, camera_mvp(w2c, model.perspective()));
  Var rast = rasterize(clip, faces, RasterOptions{S, S, 1, RasterBackend::kAuto});
  const PixelList covered = covered_pixels(rast);
  PixelList px;
  px.views = 1;
  px.height = S;
  px.width = S;
  for (int32_t i : covered.index)
    if (frame.mask[i] > real(0.9)) px.index.push_back(i);
  px.view_offsets = {0, px.size()};
  TextureTargets out;
  out.pixels = px.size();
  if (px.size() == 0) return out;
  out.canonical = interpolate_pixels(t.constant(r.base_vertices), rast, faces, px).value();
  out.features = repeat_rows(r.feat_out, px.size());
  Var rotation, campos;
  camera_of(w2c, rotation, campos);
  Var pos = interpolate_pixels(posed, rast, faces, px);
  Var n_geom = gather_face_values(face_normals(posed, faces), rast, px);
  Var n_smooth = interpolate_pixels(vertex_normals(posed, faces), rast, faces, px);
  out.shading = shade_diffuse(pos, n_geom, n_smooth, campos, rotation, t.constant(r.light), px).value();
  out.target = Tensor(Shape{px.size(), 3});
  for (int64_t p = 0; p < px.size(); ++p)
    for (int c = 0; c < 3; ++c) out.target[p * 3 + c] = frame.rgb[int64_t(px.index[size_t(p)]) * 3 + c];
  return out;
}

Var texture_loss(const ParamVars& pv, const Appearance& appearance, const TextureTargets& x) {
  Tape& t = pv.tape();
  Var albedo = appearance.albedo(pv, t.constant(x.canonical), t.constant(x.features));
  return mean(square(albedo * t.constant(x.shading) - t.constant(x.target)));
}

// Wall and process CPU seconds (all threads) of the stages; CPU time is what a loaded machine
// does not inflate.
double cpu_now() {
  timespec ts{};
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
  return double(ts.tv_sec) + 1e-9 * double(ts.tv_nsec);
}
struct StageClock {
  std::chrono::steady_clock::time_point wall = std::chrono::steady_clock::now(), wall0 = wall;
  double cpu = cpu_now(), cpu0 = cpu;
  void lap(AnimateReport& r, const std::string& stage) {
    const auto w = std::chrono::steady_clock::now();
    const double c = cpu_now();
    r.seconds.emplace_back(stage, std::chrono::duration<double>(w - wall).count());
    r.cpu_seconds.emplace_back(stage, c - cpu);
    wall = w;
    cpu = c;
  }
  void total(AnimateReport& r) const {
    r.seconds.emplace_back("total", std::chrono::duration<double>(wall - wall0).count());
    r.cpu_seconds.emplace_back("total", cpu - cpu0);
  }
};

}  // namespace

ImageFrame load_image_frame(const AnimateInputs& in, int size) {
  PONY_CHECK(size >= 4, "animate: model image size ", size, " is too small");
  PONY_CHECK(fs::exists(in.image), "animate: image ", in.image.string(), " does not exist");
  cv::Mat image = data::read_image_rgb(in.image);
  const int iw = image.cols, ih = image.rows;
  cv::Mat mask;
  if (in.mask) {
    mask = data::read_mask_channel(*in.mask);
    PONY_CHECK(mask.cols == iw && mask.rows == ih, "animate: mask ", in.mask->string(), " is ", mask.cols, "x",
               mask.rows, ", expected the size of the image ", in.image.string(), " (", iw, "x", ih, ")");
  }
  ImageFrame out;
  cv::Mat tiles;
  fs::path feat_path;
  if (in.features) {
    feat_path = *in.features;
    out.features_source = "file";
  } else if (fs::exists(sibling_features(in.image))) {
    feat_path = sibling_features(in.image);
    out.features_source = "sibling";
  } else {
    out.features_source = "neutral";
  }
  if (!feat_path.empty()) {
    PONY_CHECK(fs::exists(feat_path), "animate: feature image ", feat_path.string(), " does not exist");
    tiles = data::read_image_rgb(feat_path);
    PONY_CHECK(tiles.type() == CV_8UC3 && tiles.cols % 6 == 0 && tiles.cols >= 6, "animate: feature image ",
               feat_path.string(), " is ", tiles.cols, "x", tiles.rows,
               ", expected 8-bit RGB with 6 tiles side by side along the width (feat16)");
    out.features_path = feat_path;
  }
  if (in.box) {
    const auto& b = *in.box;
    PONY_CHECK(b[2] >= 1 && b[3] >= 1, "animate: --box ", b[0], ",", b[1], ",", b[2], ",", b[3],
               ": width and height must be at least 1 pixel");
    image = crop_region(image, b, 1, 1);
    if (!mask.empty()) mask = crop_region(mask, b, 1, 1);
  }

  FrameBatch& f = out.batch;
  f.B = f.T = 1;
  f.H = f.W = size;
  const int64_t P = int64_t(size) * size;
  f.rgb = Tensor(Shape{1, size, size, 3});
  const cv::Mat rgb = resize_to(image, size);
  for (int64_t i = 0; i < P * 3; ++i) f.rgb[i] = real(rgb.data[i] / 255.0);
  f.mask = Tensor(Shape{1, size, size});
  if (!mask.empty()) {
    const cv::Mat m = data::resize_mask_nearest(mask.isContinuous() ? mask : mask.clone(), size);
    for (int64_t i = 0; i < P; ++i) f.mask[i] = real(m.data[i] / 255.0);
    out.has_mask = true;
  }
  f.dt = Tensor(Shape{1, size, size, 2});
  f.valid = Tensor::full(Shape{1, size, size}, real(1));
  f.feat = Tensor::full(Shape{1, size, size, 16}, real(kFeatureBackground));
  if (!tiles.empty()) {
    const int tw = tiles.cols / 6, th = tiles.rows;
    for (int k = 0; k < 6; ++k) {
      cv::Mat tile = tiles(cv::Rect(k * tw, 0, tw, th));
      if (in.box) tile = crop_region(tile, *in.box, double(tw) / iw, double(th) / ih);
      cv::Mat resized;
      tile.convertTo(resized, CV_32FC3, 1.0 / 255.0);
      if (resized.rows != size || resized.cols != size) {
        cv::Mat r;
        cv::resize(resized, r, cv::Size(size, size), 0, 0, cv::INTER_LINEAR);
        resized = r;
      }
      for (int y = 0; y < size; ++y) {
        const float* src = resized.ptr<float>(y);
        for (int x = 0; x < size; ++x)
          for (int c = 0; c < 3 && 3 * k + c < 16; ++c)
            f.feat[(int64_t(y) * size + x) * 16 + 3 * k + c] = real(src[3 * x + c]);
      }
    }
  }
  return out;
}

ImageReconstruction reconstruct_image(train::PonymationModel& model, int64_t iter, const FrameBatch& frame) {
  PONY_CHECK(frame.B == 1 && frame.T == 1, "reconstruct_image: expected one frame, got B ", frame.B, " T ", frame.T);
  Tape tape;
  NoGradGuard ng;
  const train::Reconstruction rec = model.reconstruct(tape, frame, iter, false);
  ImageReconstruction r;
  r.base_vertices = rec.base.vertices.value();
  const int64_t V = r.base_vertices.shape()[0];
  PONY_CHECK(V > 0 && !rec.base.faces.empty(), "animate: the model's base mesh is empty (an untrained or broken SDF)");
  r.posed = rec.meshes.posed.value().reshaped(Shape{V, 3});
  r.w2c = rec.viewpoint.w2c.value();
  r.feat_out = rec.encoder.feat_out.value();
  const ParamVars pv(tape);
  r.light = model.appearance().light(pv, rec.encoder.feat_out).value();
  // The same skeleton shape_forward estimated on this instance mesh.
  const ShapeModelOptions& so = model.shape().options();
  SkeletonOptions sk = so.skeleton;
  sk.attach_legs = iter >= so.schedule.attach_legs_iter;
  r.instance = rig_mesh(rec.meshes.instance.value().reshaped(Shape{V, 3}), rec.base.faces, sk);
  const int S = frame.H;
  r.mask = rec.render.mask.value().reshaped(Shape{S, S});
  r.rgb = rec.render.rgb.value().reshaped(Shape{S, S, 3});
  return r;
}

void use_rendered_mask(FrameBatch& frame, const ImageReconstruction& r) {
  PONY_CHECK(r.mask.numel() == frame.mask.numel(), "use_rendered_mask: rendered mask ", r.mask.shape().str(),
             " does not match the frame's ", frame.mask.shape().str());
  for (int64_t i = 0; i < frame.mask.numel(); ++i) frame.mask[i] = r.mask[i] > real(0.5) ? real(1) : real(0);
}

double texture_rgb_loss(train::PonymationModel& model, const ImageReconstruction& r, const FrameBatch& frame) {
  const TextureTargets x = texture_targets(model, r, frame);
  if (x.pixels == 0) return 0;
  Tape tape;
  NoGradGuard ng;
  return double(texture_loss(ParamVars(tape), model.appearance(), x).item());
}

FinetuneResult finetune_texture(train::PonymationModel& model, const ImageReconstruction& r, const FrameBatch& frame,
                                int iterations, double lr) {
  PONY_CHECK(iterations >= 0, "finetune: iterations must be >= 0, got ", iterations);
  PONY_CHECK(lr > 0, "finetune: lr must be positive, got ", lr);
  FinetuneResult out;
  out.lr = lr;
  const TextureTargets x = texture_targets(model, r, frame);
  out.pixels = x.pixels;
  if (x.pixels == 0 || iterations == 0) {
    out.loss_before = out.loss_after = x.pixels ? texture_rgb_loss(model, r, frame) : 0;
    return out;
  }
  ParamStore& store = model.params();
  std::vector<std::pair<std::string, bool>> was_frozen;
  for (const Param& p : store) was_frozen.emplace_back(p.name(), p.frozen());
  store.freeze("");
  store.unfreeze("texture");
  {
    Adam adam(store, AdamOptions{lr});
    Tape tape;
    for (int it = 0; it < iterations; ++it) {
      tape.clear();
      Var loss = texture_loss(ParamVars(tape), model.appearance(), x);
      if (it == 0) out.loss_before = double(loss.item());
      store.zero_grad();
      tape.backward(loss);
      adam.step();
    }
    store.zero_grad();
  }
  for (const auto& [name, frozen] : was_frozen) frozen ? store.freeze(name) : store.unfreeze(name);
  out.iterations = iterations;
  Tape tape;
  NoGradGuard ng;
  out.loss_after = double(texture_loss(ParamVars(tape), model.appearance(), x).item());
  return out;
}

Tensor sample_motion(const train::PonymationModel& model, int frames, uint64_t seed, int chain_steps) {
  SampleOptions so;
  so.count = 1;
  so.frames = frames;
  so.seed = seed;
  so.chain_steps = chain_steps;
  const Tensor a = sample_angles(model, so, "(the loaded model)");
  return a.reshaped(Shape{frames, a.shape()[2], 3});
}

std::vector<cv::Mat> render_colored(const Tensor& posed, const std::vector<int32_t>& faces, const Tensor& colors,
                                    const Tensor& light, const Tensor& w2c, const Perspective& perspective, int size) {
  PONY_CHECK(posed.ndim() == 3 && w2c.ndim() == 3 && w2c.shape()[0] == posed.shape()[0], "render_colored: posed ",
             posed.shape().str(), " and w2c ", w2c.shape().str(), ", expected [N,V,3] and [N,4,4]");
  const int64_t N = posed.shape()[0], V = posed.shape()[1];
  constexpr int kSpp = 2, kChunk = 8;
  const int R = size * kSpp;
  std::vector<cv::Mat> out;
  for (int64_t first = 0; first < N; first += kChunk) {
    const int64_t n = std::min<int64_t>(kChunk, N - first);
    Tensor p(Shape{n, V, 3}), w(Shape{n, 4, 4});
    std::copy(posed.data() + first * V * 3, posed.data() + (first + n) * V * 3, p.data());
    std::copy(w2c.data() + first * 16, w2c.data() + (first + n) * 16, w.data());
    Tape t;
    NoGradGuard ng;
    Var P = t.constant(p), W = t.constant(w);
    Var rast =
        rasterize(project_vertices(P, camera_mvp(W, perspective)), faces, RasterOptions{R, R, 1, RasterBackend::kAuto});
    const PixelList px = covered_pixels(rast);
    std::vector<cv::Mat> big(static_cast<size_t>(n));
    for (auto& m : big) m = cv::Mat(R, R, CV_32FC3, cv::Scalar::all(kVideoBackground));
    if (px.size() > 0) {
      Var rotation, campos;
      camera_of(W, rotation, campos);
      Var col = interpolate_pixels(t.constant(colors), rast, faces, px);
      Var pos = interpolate_pixels(P, rast, faces, px);
      Var n_geom = gather_face_values(face_normals(P, faces), rast, px);
      Var n_smooth = interpolate_pixels(vertex_normals(P, faces), rast, faces, px);
      Var shading = shade_diffuse(pos, n_geom, n_smooth, campos, rotation, t.constant(repeat_rows(light, n)), px);
      const Tensor rgb = (col * shading).value();
      for (int64_t i = 0; i < px.size(); ++i) {
        const int64_t flat = px.index[size_t(i)], view = flat / (int64_t(R) * R), pix = flat % (int64_t(R) * R);
        float* dst = big[size_t(view)].ptr<float>(int(pix / R)) + 3 * (pix % R);
        for (int c = 0; c < 3; ++c) dst[c] = float(std::clamp(double(rgb[i * 3 + c]), 0.0, 1.0));
      }
    }
    for (auto& m : big) {
      cv::Mat small, bytes;
      cv::resize(m, small, cv::Size(size, size), 0, 0, cv::INTER_AREA);
      small.convertTo(bytes, CV_8UC3, 255.0);
      out.push_back(bytes);
    }
  }
  return out;
}

AnimateReport animate(train::PonymationModel& model, int64_t iter, const AnimateInputs& in, const AnimateOptions& o,
                      const std::function<void(const std::string&)>& message) {
  auto note = [&](const std::string& m) {
    if (message)
      message(m);
    else
      std::fprintf(stderr, "pony animate: %s\n", m.c_str());
  };
  PONY_CHECK(!o.out_dir.empty(), "animate: no output directory");
  PONY_CHECK(o.fps > 0 && o.fps <= 240, "animate: fps must be in (0, 240], got ", o.fps);
  PONY_CHECK(o.video_size >= 16 && o.video_size <= 4096 && o.video_size % 2 == 0, "animate: video size ", o.video_size,
             " must be even and in [16, 4096]");
  PONY_CHECK(o.finetune >= 0 && o.finetune <= 100000, "animate: finetune iterations must be in [0, 100000], got ",
             o.finetune);
  PONY_CHECK(o.frames >= 0 && o.frames <= 10000 && o.seconds >= 0 && o.seconds * o.fps <= 10000, "animate: frames ",
             o.frames, " / seconds ", o.seconds, " out of range (at most 10000 frames)");
  const int window = model.config().train.stage2.frames;
  const int T = o.frames > 0 ? o.frames : o.seconds > 0 ? std::max(1, int(std::lround(o.seconds * o.fps))) : window;
  const int Tt = o.turntable_frames < 0 ? T : o.turntable_frames;
  PONY_CHECK(Tt <= 10000, "animate: turntable frames ", Tt, " out of range (at most 10000)");
  (void)model.vae();  // fail before any work when the model has no motion VAE

  AnimateReport rep;
  rep.image = in.image;
  rep.frames = T;
  rep.turntable_frames = Tt;
  rep.video_size = o.video_size;
  rep.fps = o.fps;
  rep.seed = o.seed;
  StageClock clock;

  // Reconstruction.
  ImageFrame frame = load_image_frame(in, model.config().render.image_size);
  rep.features_source = frame.features_source;
  if (frame.features_source == "neutral" && model.encoder().kind() == "conv")
    note("no feature image (--features, or " + sibling_features(in.image).filename().string() +
         " beside the image): the encoder sees neutral features (127/255)");
  ImageReconstruction r = reconstruct_image(model, iter, frame.batch);
  if (frame.has_mask) {
    rep.mask_source = "file";
  } else {
    use_rendered_mask(frame.batch, r);
    rep.mask_source = "estimated";
    int64_t fg = 0;
    for (int64_t i = 0; i < frame.batch.mask.numel(); ++i) fg += frame.batch.mask[i] > 0;
    note("no --mask: estimated the mask from the model's own reconstruction (rendered mask > 0.5, " +
         std::to_string(fg) + " pixels)");
  }
  clock.lap(rep, "reconstruction");

  // Fine-tuning.
  if (o.finetune > 0) {
    rep.finetune = finetune_texture(model, r, frame.batch, o.finetune, o.finetune_lr);
    if (rep.finetune.pixels == 0) note("finetune skipped: the reconstruction covers no pixel inside the mask");
  } else {
    rep.finetune.lr = o.finetune_lr;
  }
  clock.lap(rep, "finetune");

  // Motion.
  const Tensor angles = sample_motion(model, T, o.seed, o.chain_steps);
  const Tensor posed = pose_rigged(r.instance, angles);
  clock.lap(rep, "motion");

  // Export. Without animate.json (written last) the directory does not describe a complete run.
  std::error_code ec;
  fs::create_directories(o.out_dir / "frames", ec);
  PONY_CHECK(!ec && fs::is_directory(o.out_dir / "frames"), "animate: cannot create the output directory ",
             (o.out_dir / "frames").string(), ec ? ": " + ec.message() : std::string());
  fs::remove(o.out_dir / "animate.json", ec);
  r.instance.colors = texture_colors(model, r.base_vertices, r.feat_out);
  const Tensor& colors = r.instance.colors;
  const int64_t V = r.instance.vertices.shape()[0];
  const double distance = model.config().pose.camera_distance;
  {
    GltfExport g = rigged_export(r.instance, angles, o.fps, "pony-animate");
    g.root_rotation = Tensor(Shape{T, 3, 3});
    g.root_translation = Tensor(Shape{T, 3});
    for (int t = 0; t < T; ++t)
      for (int i = 0; i < 3; ++i) {
        for (int j = 0; j < 3; ++j) g.root_rotation[(t * 3 + i) * 3 + j] = r.w2c[i * 4 + j];
        g.root_translation[t * 3 + i] = r.w2c[i * 4 + 3] + (i == 2 ? real(distance) : real(0));
      }
    write_glb((o.out_dir / "animation.glb").string(), g);
    rep.files.push_back("animation.glb");
  }
  // Input camera for the T frames, then the turntable (motion looping).
  Tensor all_posed(Shape{T + Tt, V, 3}), all_w2c(Shape{T + Tt, 4, 4});
  for (int k = 0; k < T + Tt; ++k) {
    const int t = k % T;
    std::copy(posed.data() + int64_t(t) * V * 3, posed.data() + int64_t(t + 1) * V * 3,
              all_posed.data() + int64_t(k) * V * 3);
    if (k < T) {
      std::copy(r.w2c.data(), r.w2c.data() + 16, all_w2c.data() + int64_t(k) * 16);
    } else {
      Tensor one(Shape{1, V, 3});
      std::copy(posed.data() + int64_t(t) * V * 3, posed.data() + int64_t(t + 1) * V * 3, one.data());
      const Tensor w = side_view_w2c(one, r.w2c, 360.0 * (k - T) / Tt);
      std::copy(w.data(), w.data() + 16, all_w2c.data() + int64_t(k) * 16);
    }
  }
  const std::vector<cv::Mat> images =
      render_colored(all_posed, r.instance.faces, colors, r.light, all_w2c, model.perspective(), o.video_size);
  const VideoInfo video = write_mp4(o.out_dir / "animation.mp4", images, o.fps);
  rep.video_codec = video.codec;
  rep.files.push_back("animation.mp4");
  // Frames of an earlier, longer run would look like part of this one.
  for (const auto& e : fs::directory_iterator(o.out_dir / "frames")) {
    const std::string name = e.path().filename().string();
    if (name.rfind("frame_", 0) == 0 && e.path().extension() == ".png") fs::remove(e.path());
  }
  for (int t = 0; t < T; ++t) {
    char name[32];
    std::snprintf(name, sizeof(name), "frame_%04d.png", t);
    data::write_image_atomic(o.out_dir / "frames" / name, images[size_t(t)]);
    rep.files.push_back(std::string("frames/") + name);
  }
  clock.lap(rep, "export");
  clock.total(rep);
  rep.files.push_back("animate.json");
  data::write_text_atomic(o.out_dir / "animate.json", report_to_json(rep));
  return rep;
}

std::string report_to_json(const AnimateReport& r) {
  nlohmann::ordered_json j;
  j["image"] = r.image.string();
  j["mask_source"] = r.mask_source;
  j["features_source"] = r.features_source;
  j["seed"] = r.seed;
  j["frames"] = r.frames;
  j["turntable_frames"] = r.turntable_frames;
  j["fps"] = r.fps;
  j["video_size"] = r.video_size;
  j["video_codec"] = r.video_codec;
  j["finetune"] = {{"iterations", r.finetune.iterations},
                   {"lr", r.finetune.lr},
                   {"pixels", r.finetune.pixels},
                   {"rgb_loss_before", r.finetune.loss_before},
                   {"rgb_loss_after", r.finetune.loss_after}};
  nlohmann::ordered_json s = nlohmann::ordered_json::object();
  for (const auto& [k, v] : r.seconds) s[k] = v;
  j["seconds"] = s;
  nlohmann::ordered_json c = nlohmann::ordered_json::object();
  for (const auto& [k, v] : r.cpu_seconds) c[k] = v;
  j["cpu_seconds"] = c;
  j["files"] = r.files;
  return j.dump(2) + "\n";
}

}  // namespace pony::infer
