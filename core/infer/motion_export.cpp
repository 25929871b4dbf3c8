// motion_export.cpp: rigged meshes, posing, angle JSON and `pony sample`'s path (motion_export.h).
#include "core/infer/motion_export.h"

#include <nlohmann/json.hpp>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdlib>

#include "autodiff/error.h"
#include "core/data/dataset_format.h"
#include "core/infer/animate.h"
#include "core/model/motion_vae.h"
#include "core/model/posing.h"
#include "render/skinning.h"

namespace pony::infer {

namespace fs = std::filesystem;

namespace {

void check_vertices(const char* op, const Tensor& v) {
  PONY_CHECK(v.ndim() == 2 && v.shape()[1] == 3 && v.shape()[0] >= 1, op, ": vertices ", v.shape().str(),
             ", expected [V,3] with V >= 1");
}

void check_angles(const char* op, const Tensor& a) {
  PONY_CHECK(a.ndim() == 3 && a.shape()[0] >= 1 && a.shape()[1] == kNumBones && a.shape()[2] == 3, op, ": angles ",
             a.shape().str(), ", expected [T,", kNumBones, ",3] with T >= 1");
}

// The double nearest the float's shortest decimal form, so the JSON shows 0.1, not 0.100000001.
double short_double(float f) {
  char buf[32];
  const auto r = std::to_chars(buf, buf + sizeof(buf) - 1, f);
  *r.ptr = 0;
  return std::strtod(buf, nullptr);
}

}  // namespace

RiggedMesh rig_mesh(const Tensor& vertices, std::vector<int32_t> faces, const SkeletonOptions& options) {
  check_vertices("rig_mesh", vertices);
  const int64_t V = vertices.shape()[0];
  PONY_CHECK(faces.size() % 3 == 0, "rig_mesh: ", faces.size(), " face indices, expected a multiple of 3");
  for (size_t i = 0; i < faces.size(); ++i)
    PONY_CHECK(faces[i] >= 0 && faces[i] < V, "rig_mesh: face index ", faces[i], " at ", i, " outside [0, ", V, ")");
  const PosingState st = estimate_posing(vertices.reshaped(Shape{1, V, 3}), 1, 1, options);
  RiggedMesh m;
  m.vertices = vertices;
  m.faces = std::move(faces);
  m.skeleton = st.skeletons.at(0);
  m.weights = st.weights.reshaped(Shape{V, kNumBones});
  return m;
}

Tensor texture_colors(const train::PonymationModel& model, const Tensor& canonical, const Tensor& feature) {
  check_vertices("texture_colors", canonical);
  const int64_t P = canonical.shape()[0], F = model.appearance().options().feature_dim;
  PONY_CHECK(feature.numel() == 0 || feature.numel() == F, "texture_colors: feature of ", feature.numel(),
             " values, expected ", F, " (feat_out) or none");
  Tensor feats(Shape{P, F});
  if (feature.numel())
    for (int64_t p = 0; p < P; ++p) std::copy_n(feature.data(), F, feats.data() + p * F);
  Tape tape;
  NoGradGuard ng;
  const ParamVars pv(tape);
  return model.appearance().albedo(pv, tape.constant(canonical), tape.constant(feats)).value();
}

RiggedMesh mean_shape(const train::PonymationModel& model) {
  BaseMesh base;
  Tensor vertices;
  {
    Tape tape;
    NoGradGuard ng;
    const ParamVars pv(tape);
    base = model.shape().base.extract(pv, model.shape().options().schedule.grid_res, 0.0);
    vertices = base.vertices.value();
  }
  SkeletonOptions so = model.shape().options().skeleton;
  so.attach_legs = true;
  RiggedMesh m = rig_mesh(vertices, base.faces, so);
  m.colors = texture_colors(model, m.vertices);
  return m;
}

GltfExport rigged_export(const RiggedMesh& mesh, const Tensor& angles, double fps, const std::string& name) {
  check_vertices("rigged_export", mesh.vertices);
  PONY_CHECK(mesh.weights.shape() == Shape({mesh.vertices.shape()[0], kNumBones}), "rigged_export: weights ",
             mesh.weights.shape().str(), ", expected [", mesh.vertices.shape()[0], ",", kNumBones, "]");
  if (angles.numel()) check_angles("rigged_export", angles);
  PONY_CHECK(std::isfinite(fps) && fps > 0, "rigged_export: fps ", fps, ", expected a positive number");
  GltfExport e;
  e.name = name;
  e.vertices = mesh.vertices;
  e.faces = mesh.faces;
  e.colors = mesh.colors;
  e.skeleton = mesh.skeleton;
  e.weights = mesh.weights;
  e.bone_names.assign(bone_names().begin(), bone_names().end());
  e.angles = angles;
  e.fps = fps;
  return e;
}

GltfExport mean_shape_export(const train::PonymationModel& model) {
  return rigged_export(mean_shape(model), {}, 10, "mean_shape");
}

Tensor pose_rigged(const RiggedMesh& mesh, const Tensor& angles) {
  check_vertices("pose_rigged", mesh.vertices);
  check_angles("pose_rigged", angles);
  const int64_t T = angles.shape()[0], V = mesh.vertices.shape()[0];
  PONY_CHECK(mesh.weights.shape() == Shape({V, kNumBones}), "pose_rigged: weights ", mesh.weights.shape().str(),
             ", expected [", V, ",", kNumBones, "]");
  const std::vector<Skeleton> skeletons(size_t(T), mesh.skeleton);
  const RestPose rest = rest_pose(skeletons);
  Tape tape;
  NoGradGuard ng;
  return linear_blend_skinning(tape.constant(angles), tape.constant(mesh.vertices), mesh.weights, rest).value();
}

const std::array<std::string, kNumBones>& bone_names() {
  // Body bones b0..b3 run from the head end (A, max z) back to the mid point, b4..b7 from the
  // tail end (B', min z); legs per quadrant Q0..Q3, foot bone first.
  static const std::array<std::string, kNumBones> names = {
      "head",          "neck",         "chest",         "front_spine",   "tail",
      "tail_base",     "hips",         "back_spine",    "front_left_foot", "front_left_lower",
      "front_left_upper", "back_left_foot", "back_left_lower", "back_left_upper", "back_right_foot",
      "back_right_lower", "back_right_upper", "front_right_foot", "front_right_lower", "front_right_upper"};
  return names;
}

std::string angles_to_json(const Tensor& angles, std::span<const std::string> names, std::span<const int> parents,
                           double fps) {
  PONY_CHECK(angles.ndim() == 3 && angles.shape()[0] >= 1 && angles.shape()[2] == 3, "angles_to_json: angles ",
             angles.shape().str(), ", expected [T,J,3] with T >= 1");
  const int64_t T = angles.shape()[0], J = angles.shape()[1];
  PONY_CHECK(int64_t(names.size()) == J && int64_t(parents.size()) == J, "angles_to_json: ", names.size(),
             " bone names and ", parents.size(), " parents for ", J, " bones");
  PONY_CHECK(std::isfinite(fps) && fps > 0, "angles_to_json: fps ", fps, ", expected a positive number");
  nlohmann::ordered_json j;
  j["format"] = "ponymation-angles-v1";
  j["units"] = "radians";
  j["convention"] =
      "per bone, XYZ Euler angles (R = Rx(a) Ry(b) Rz(c)) in the bone's rest frame (local z along the bone, "
      "x lateral), applied before the parents' rotations (REFERENCE.md 6.2)";
  j["fps"] = fps;
  j["frames"] = T;
  nlohmann::ordered_json bones = nlohmann::ordered_json::array();
  for (int64_t b = 0; b < J; ++b) {
    PONY_CHECK(parents[size_t(b)] >= -1 && parents[size_t(b)] < J, "angles_to_json: bone ", b, " has parent ",
               parents[size_t(b)], ", expected -1 or a bone index below ", J);
    bones.push_back({{"name", names[size_t(b)]}, {"parent", parents[size_t(b)]}});
  }
  j["bones"] = bones;
  nlohmann::ordered_json frames = nlohmann::ordered_json::array();
  for (int64_t t = 0; t < T; ++t) {
    nlohmann::ordered_json frame = nlohmann::ordered_json::array();
    for (int64_t b = 0; b < J; ++b) {
      const real* a = angles.data() + (t * J + b) * 3;
      for (int k = 0; k < 3; ++k)
        PONY_CHECK(std::isfinite(double(a[k])), "angles_to_json: angle (frame ", t, ", bone ", b, ", axis ", k,
                   ") is ", double(a[k]), ", expected a finite number");
      // Written at float precision: that is all the model has, and it keeps the file short.
      frame.push_back({short_double(float(a[0])), short_double(float(a[1])), short_double(float(a[2]))});
    }
    frames.push_back(frame);
  }
  j["angles"] = frames;
  return j.dump() + "\n";
}

void write_angles_json(const fs::path& path, const Tensor& angles, std::span<const std::string> names,
                       std::span<const int> parents, double fps) {
  data::write_text_atomic(path, angles_to_json(angles, names, parents, fps));
}

void check_has_vae(const train::PonymationModel& model, const std::string& checkpoint) {
  PONY_CHECK(model.has_vae(), "model ", checkpoint,
             " has no motion VAE (no vae.* parameters): train stage 2 first (pony train --phase stage2)");
}

Tensor sample_angles(const train::PonymationModel& model, const SampleOptions& o, const std::string& checkpoint,
                     SampleReport* report) {
  check_has_vae(model, checkpoint);
  PONY_CHECK(o.count >= 1 && o.count <= 100000, "sample: --n ", o.count, ", expected 1 to 100000 sequences");
  PONY_CHECK(o.frames >= 1 && o.frames <= 1000000, "sample: --frames ", o.frames, ", expected 1 to 1000000");
  const MotionVAE& vae = model.vae();
  const int window = o.window > 0 ? o.window : model.config().train.stage2.frames;
  const double scale = o.scale > 0 ? o.scale : model.config().vae.sample_scale;
  PONY_CHECK(std::isfinite(scale) && scale > 0, "sample: --scale ", scale, ", expected a positive number");
  PONY_CHECK(window >= 1, "sample: VAE window of ", window, " frames, expected at least 1");
  const int64_t N = o.count, T = o.frames, J = vae.options().bones;
  Rng rng(o.seed);
  if (report) {
    report->window = window;
    report->chained = T > window;
    report->samples.assign(size_t(N), {});
  }
  if (T <= window) {
    Tape tape;
    NoGradGuard ng;
    const ParamVars pv(tape);
    return sample(pv, vae, int(N), int(T), rng, scale).value();
  }
  // Longer than the windows the VAE was trained on: chain windows with optimised transitions.
  PONY_CHECK(o.overlap >= 2 && o.overlap < window, "sample: ", T, " frames exceed the VAE window of ", window,
             " frames, and chaining needs an overlap in [2, ", window - 1, "], got ", o.overlap);
  ChainOptions co;
  co.frames = window;
  co.overlap = o.overlap;
  co.steps = o.chain_steps;
  co.scale = scale;
  co.windows = int((T - o.overlap + (window - o.overlap) - 1) / (window - o.overlap));
  Tensor out(Shape{N, T, J, 3});
  for (int64_t n = 0; n < N; ++n) {
    const ChainResult c = chain_samples(vae, co, rng);
    PONY_CHECK(c.angles.shape()[1] >= T, "sample: chaining made ", c.angles.shape()[1], " frames, expected ", T);
    std::copy_n(c.angles.data(), T * J * 3, out.data() + n * T * J * 3);
    if (report) {
      report->samples[size_t(n)].join_before = c.join_before;
      report->samples[size_t(n)].join_after = c.join_after;
    }
  }
  return out;
}

Tensor default_view_w2c(int64_t n) {
  const double a = -120.0 * 3.14159265358979323846 / 180, c = std::cos(a), s = std::sin(a);
  const double m[16] = {c, 0, s, 0, 0, 1, 0, 0, -s, 0, c, -14, 0, 0, 0, 1};
  Tensor w(Shape{n, 4, 4});
  for (int64_t i = 0; i < n; ++i)
    for (int k = 0; k < 16; ++k) w[i * 16 + k] = real(m[k]);
  return w;
}

cv::Mat render_filmstrip(const train::PonymationModel& model, const RiggedMesh& mesh, const Tensor& angles, int size) {
  PONY_CHECK(size >= 16 && size <= 1024 && size % 2 == 0, "sample: strip size ", size, " must be even and in [16, 1024]");
  const Tensor posed = pose_rigged(mesh, angles);
  const int64_t T = posed.shape()[0];
  Tensor light;
  {
    Tape tape;
    NoGradGuard ng;
    const Tensor neutral(Shape{1, int64_t(model.appearance().options().feature_dim)});
    light = model.appearance().light(ParamVars(tape), tape.constant(neutral)).value();
  }
  Tensor colors = mesh.colors;
  if (colors.numel() == 0) colors = Tensor::full(mesh.vertices.shape(), real(0.7));
  // The animal fills about a third of the default view: render at twice the size and frame the
  // union of the frames' silhouettes (a square with a 10% margin), the same crop in every frame.
  const int big = 2 * size;
  std::vector<cv::Mat> frames =
      render_colored(posed, mesh.faces, colors, light, default_view_w2c(T), model.perspective(), big);
  cv::Rect box;
  const uint8_t bg = uint8_t(std::lround(kVideoBackground * 255.0));
  for (const cv::Mat& f : frames) {
    cv::Mat fg;
    cv::inRange(f, cv::Scalar::all(bg), cv::Scalar::all(bg), fg);
    cv::bitwise_not(fg, fg);
    const cv::Rect r = cv::boundingRect(fg);
    if (r.area() > 0) box = box.area() > 0 ? (box | r) : r;
  }
  if (box.area() == 0) box = cv::Rect(0, 0, big, big);
  const int side = std::min(big, int(std::lround(1.2 * std::max(box.width, box.height))));
  const int x0 = std::clamp(box.x + box.width / 2 - side / 2, 0, big - side);
  const int y0 = std::clamp(box.y + box.height / 2 - side / 2, 0, big - side);
  for (cv::Mat& f : frames) {
    cv::Mat crop;
    cv::resize(f(cv::Rect(x0, y0, side, side)), crop, cv::Size(size, size), 0, 0, cv::INTER_AREA);
    f = crop;
  }
  cv::Mat strip;
  cv::hconcat(frames, strip);
  return strip;
}

SampleReport write_samples(const train::PonymationModel& model, const SampleOptions& o, const fs::path& out_dir,
                           const std::string& checkpoint) {
  PONY_CHECK(std::isfinite(o.fps) && o.fps > 0, "sample: --fps ", o.fps, ", expected a positive number");
  // Everything that can fail on bad input happens before the first file is written.
  SampleReport report;
  const Tensor angles = sample_angles(model, o, checkpoint, &report);
  const RiggedMesh mesh = mean_shape(model);
  const int64_t T = o.frames, per = T * kNumBones * 3;
  PONY_CHECK(o.strip_size == 0 || (o.strip_size >= 16 && o.strip_size <= 1024 && o.strip_size % 2 == 0 &&
                                   int64_t(o.strip_size) * T <= 32768),
             "sample: --strip ", o.strip_size, " must be even, in [16, 1024], and the strip (", T,
             " frames) at most 32768 px wide");
  const auto& names = bone_names();
  const std::vector<int> parents(mesh.skeleton.parent.begin(), mesh.skeleton.parent.end());

  std::error_code ec;
  fs::create_directories(out_dir, ec);
  PONY_CHECK(!ec && fs::is_directory(out_dir), "sample: cannot create the output directory ", out_dir.string(), ": ",
             ec.message());
  // A list from an earlier run must not vouch for files this run has not finished.
  fs::remove(out_dir / "samples.json", ec);
  PONY_CHECK(!ec, "sample: cannot replace ", (out_dir / "samples.json").string(), ": ", ec.message());
  nlohmann::ordered_json list = nlohmann::ordered_json::array();
  for (int64_t n = 0; n < o.count; ++n) {
    const Tensor a(Shape{T, kNumBones, 3}, std::span<const real>(angles.data() + n * per, size_t(per)));
    SampleRecord& r = report.samples[size_t(n)];
    const std::string stem = "sample_" + std::to_string(n);
    r.json = stem + ".json";
    r.glb = stem + ".glb";
    write_angles_json(out_dir / r.json, a, names, parents, o.fps);
    write_glb((out_dir / r.glb).string(), rigged_export(mesh, a, o.fps, stem));
    nlohmann::ordered_json e = {{"json", r.json}, {"glb", r.glb}};
    if (o.strip_size > 0) {
      r.strip = stem + ".png";
      data::write_image_atomic(out_dir / r.strip, render_filmstrip(model, mesh, a, o.strip_size));
      e["strip"] = r.strip;
    }
    if (report.chained) {
      e["join_before"] = r.join_before;
      e["join_after"] = r.join_after;
    }
    list.push_back(e);
  }
  nlohmann::ordered_json j;
  j["model"] = checkpoint;
  j["count"] = o.count;
  j["frames"] = T;
  j["fps"] = o.fps;
  j["seed"] = o.seed;
  j["scale"] = o.scale > 0 ? o.scale : model.config().vae.sample_scale;
  j["vae_window"] = report.window;
  j["chained"] = report.chained;
  j["mean_shape"] = {{"vertices", mesh.vertices.shape()[0]},
                     {"faces", mesh.faces.size() / 3},
                     {"grid_res", model.shape().options().schedule.grid_res}};
  j["samples"] = list;
  data::write_text_atomic(out_dir / "samples.json", j.dump(2) + "\n");
  return report;
}

}  // namespace pony::infer
