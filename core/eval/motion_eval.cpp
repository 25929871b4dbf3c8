// motion_eval.cpp: windows, generators, MCD and motion strength of `pony eval --motion`
// (motion_eval.h).
#include "core/eval/motion_eval.h"

#include <algorithm>
#include <cmath>

#include <nlohmann/json.hpp>

#include "autodiff/error.h"
#include "core/data/clip_loader.h"
#include "core/data/dataset_scan.h"
#include "core/eval/mesh_camera.h"
#include "core/eval/motion_metrics.h"
#include "core/model/motion_vae.h"
#include "core/model/renderer.h"
#include "core/train/stack_clips.h"
#include "render/skeleton.h"
#include "render/skeleton_angles.h"
#include "render/skinning.h"

namespace pony::eval {

namespace fs = std::filesystem;

namespace {

constexpr int kReferenceFrames = 10;  // the reference's generated sequence length

// Rows [first, first + count) of a tensor along dim 0, with the same trailing shape.
Tensor rows(const Tensor& t, int64_t first, int64_t count) {
  Shape s = t.shape();
  const int64_t per = t.numel() / s[0];
  s.dims[0] = int32_t(count);
  Tensor out(s);
  std::copy(t.data() + first * per, t.data() + (first + count) * per, out.data());
  return out;
}

// Row `row` of t repeated `count` times along dim 0.
Tensor repeat_row(const Tensor& t, int64_t row, int64_t count) {
  Shape s = t.shape();
  const int64_t per = t.numel() / s[0];
  s.dims[0] = int32_t(count);
  Tensor out(s);
  for (int64_t i = 0; i < count; ++i) std::copy(t.data() + row * per, t.data() + (row + 1) * per, out.data() + i * per);
  return out;
}

SkeletonOptions skeleton_options(const train::PonymationModel& model, int64_t iter) {
  SkeletonOptions so = model.shape().options().skeleton;
  so.attach_legs = iter >= model.shape().options().schedule.attach_legs_iter;
  return so;
}

void check_angles(const Tensor& angles, int64_t T, const char* what) {
  PONY_CHECK(angles.shape() == Shape({T, kNumBones, 3}), what, ": angles ", angles.shape().str(), ", expected [", T,
             ",", kNumBones, ",3]");
}

nlohmann::json chamfer_json(const ChamferResult& c) {
  return {{"mcd", c.mcd},
          {"generated_to_reference", c.generated_to_reference},
          {"reference_to_generated", c.reference_to_generated},
          {"generated", c.generated},
          {"reference", c.reference}};
}

nlohmann::json strength_json(const MotionStrengthResult& s) {
  return {{"motion_strength", s.strength}, {"pairs", s.pairs}, {"sequences", s.sequences}};
}

}  // namespace

KeypointRegressor fit_motion_map(const std::vector<FramePrediction>& train_predictions,
                                 const std::vector<FrameTruth>& train_truths, double ridge) {
  const std::vector<FramePrediction> aligned = align_predictions(train_predictions, train_truths);
  PONY_CHECK(!train_truths.empty(), "pony eval --motion: no training frames to fit the joints-to-keypoints map");
  std::vector<Eigen::MatrixXd> X, Y;
  for (size_t i = 0; i < aligned.size(); ++i) {
    check_prediction(aligned[i], "pony eval --motion (training split)", true);
    X.push_back(projected_joints(aligned[i]) * (kMotionCropPixels / aligned[i].image_size));
    Y.push_back(keypoints_2d_matrix(train_truths[i].gt) * (kMotionCropPixels / train_truths[i].gt.image_size));
  }
  return fit_keypoint_regressor(X, Y, ridge, "pony eval --motion: fitting the 2D map on the training split");
}

std::vector<MotionWindow> motion_windows(train::PonymationModel& model, int64_t iter, const fs::path& root,
                                         const std::string& split, int frames) {
  data::ScanOptions so;
  so.features_optional = true;
  const data::DatasetIndex index = data::scan_dataset(root, split, so);
  PONY_CHECK(!index.sequences.empty(), "pony eval --motion: ", (root / split).string(), " holds no sequence");
  int shortest = int(index.sequences[0].frames.size());
  for (const auto& s : index.sequences) shortest = std::min(shortest, int(s.frames.size()));
  const int T = frames > 0 ? frames : std::min(kReferenceFrames, shortest);
  PONY_CHECK(T >= 2, "pony eval --motion: windows of ", T, " frames, expected at least 2");

  const int size = model.config().render.image_size;
  data::LoaderOptions lo;
  lo.frames = T;
  lo.image_size = size;
  lo.shuffle = false;
  lo.flip = false;
  lo.threads = 0;
  const SkeletonOptions skel = skeleton_options(model, iter);
  const bool articulated = iter >= model.shape().options().schedule.articulation_iter;

  std::vector<MotionWindow> out;
  for (size_t s = 0; s < index.sequences.size(); ++s) {
    const data::Sequence& seq = index.sequences[s];
    for (int start = 0; start + T <= int(seq.frames.size()); start += T) {
      const data::Clip clip = data::load_clip(index, data::Sample{s, start}, lo, false);
      PONY_CHECK(clip.padded == 0 && clip.first_frame == start, "pony eval --motion: sequence ", seq.name,
                 ": the window at frame ", start, " did not load ", T, " whole frames");
      MotionWindow w;
      w.sequence = seq.name;
      w.first_frame = start;
      for (int t = 0; t < T; ++t) {
        PONY_CHECK(clip.ground_truth.at(size_t(t)).has_value(), "pony eval --motion: ",
                   (seq.dir / (clip.frame_ids.at(size_t(t)) + "_gt.json")).string(),
                   " is missing: the motion metrics need ground-truth keypoints_2d");
        const data::GroundTruth& gt = *clip.ground_truth[size_t(t)];
        PONY_CHECK(gt.keypoints_2d.size() == 17 && gt.image_size > 0, "pony eval --motion: ",
                   (seq.dir / (clip.frame_ids[size_t(t)] + "_gt.json")).string(), ": keypoints_2d holds ",
                   gt.keypoints_2d.size(), " points (image_size ", gt.image_size, "), expected 17");
        w.truth.push_back(keypoints_2d_matrix(gt) * (kMotionCropPixels / gt.image_size));
      }
      const FrameBatch fb = train::stack_clips({clip});
      Tape tape;
      NoGradGuard ng;
      const train::Reconstruction r = model.reconstruct(tape, fb, iter, false);
      w.w2c = r.viewpoint.w2c.value();
      w.feat_out = r.encoder.feat_out.value();
      w.recon_angles = articulated && r.meshes.angles.valid() ? r.meshes.angles.value() : static_angles(T);
      w.posing = estimate_posing(r.meshes.instance.value(), 1, T, skel);
      out.push_back(std::move(w));
    }
  }
  PONY_CHECK(!out.empty(), "pony eval --motion: no sequence of ", (root / split).string(), " has ", T, " frames");
  return out;
}

KeypointSequence window_keypoints(const MotionWindow& window, const Tensor& angles, const KeypointRegressor& map,
                                  const Perspective& perspective, int image_size) {
  const int64_t T = int64_t(window.truth.size());
  check_angles(angles, T, "window_keypoints");
  Tensor bones;
  {
    Tape tape;
    NoGradGuard ng;
    bones = pose_bones(bone_transforms(tape.constant(angles), window.posing.rest), window.posing.rest).value();
  }
  const std::string what = "window " + window.sequence + "/" + std::to_string(window.first_frame) + " joints";
  KeypointSequence out;
  for (int64_t t = 0; t < T; ++t) {
    const real* m = window.w2c.data() + t * 16;
    Eigen::MatrixXd uv(kNumBones, 2);
    for (int j = 0; j < kNumBones; ++j) {
      const real* b = bones.data() + (t * kNumBones + j) * 6;
      double cam[3];
      for (int i = 0; i < 3; ++i) {
        cam[i] = double(m[i * 4 + 3]);
        for (int k = 0; k < 3; ++k) cam[i] += double(m[i * 4 + k]) * 0.5 * double(b[k] + b[k + 3]);
      }
      const auto p = project_camera_point(cam, perspective.fov_y_deg, image_size, what.c_str());
      uv(j, 0) = p[0] * kMotionCropPixels / image_size;
      uv(j, 1) = p[1] * kMotionCropPixels / image_size;
    }
    out.push_back(map.apply(uv));
  }
  return out;
}

MeanShape mean_shape(const train::PonymationModel& model, int64_t iter, int T) {
  PONY_CHECK(T >= 1, "mean_shape: ", T, " frames, expected at least 1");
  MeanShape m;
  {
    Tape tape;
    NoGradGuard ng;
    const ParamVars pv(tape);
    const BaseMesh base = model.shape().base.extract(pv, model.shape().grid_resolution(iter), 0.0);
    PONY_CHECK(base.num_vertices() > 0 && !base.faces.empty(),
               "pony eval --motion: the model's base shape is empty (no surface at iteration ", iter, ")");
    m.vertices = base.vertices.value();
    m.faces = base.faces;
  }
  m.posing = estimate_posing(repeat_row(m.vertices.reshaped(Shape{1, m.vertices.shape()[0], 3}), 0, T), 1, T,
                             skeleton_options(model, iter));
  return m;
}

std::vector<cv::Mat> render_motion(const train::PonymationModel& model, const MeanShape& mean, const Tensor& angles,
                                   const MotionWindow& window, int size) {
  const int64_t T = angles.shape()[0];
  check_angles(angles, T, "render_motion");
  PONY_CHECK(mean.posing.B == 1 && mean.posing.T == T, "render_motion: the mean shape is posed for ", mean.posing.T,
             " frames, the angles have ", T);
  PONY_CHECK(size >= 32, "render_motion: size ", size, ", expected at least 32");
  const int64_t V = mean.vertices.shape()[0];
  Tensor posed;
  {
    Tape tape;
    NoGradGuard ng;
    const Tensor instance = repeat_row(mean.vertices.reshaped(Shape{1, V, 3}), 0, T);
    posed = linear_blend_skinning(tape.constant(angles), tape.constant(instance), mean.posing.weights, mean.posing.rest)
                .value();
  }
  // Only the pixel grid changes: the camera is a field of view, so the same view at 256 pixels.
  config::RenderConfig rc = model.config().render;
  rc.image_size = size;
  const RenderVis vis = render_vis(model.appearance(), posed, mean.vertices, mean.faces, repeat_row(window.w2c, 0, T),
                                   repeat_row(window.feat_out, 0, T), rc, model.perspective());
  std::vector<cv::Mat> frames;
  const size_t bytes = size_t(size) * size * 3;
  for (int64_t t = 0; t < T; ++t) {
    cv::Mat m(size, size, CV_8UC3);
    std::copy(vis.rgb.begin() + ptrdiff_t(bytes * size_t(t)), vis.rgb.begin() + ptrdiff_t(bytes * size_t(t + 1)), m.data);
    frames.push_back(m);
  }
  return frames;
}

Tensor static_angles(int T) { return Tensor(Shape{T, kNumBones, 3}); }

Tensor random_angles(int T, const AngleConstraints& constraints, Rng& rng) {
  const Tensor scale = angle_constraint_scale(constraints);
  Tensor a = Tensor::uniform(Shape{T, kNumBones, 3}, rng, real(-1), real(1));
  for (int64_t i = 0; i < a.numel(); ++i) a[i] *= scale[i % (kNumBones * 3)];
  return a;
}

MotionEvalResult evaluate_motion(train::PonymationModel& model, int64_t iter, const fs::path& root,
                                 const std::string& split, const std::vector<FramePrediction>& train_predictions,
                                 const std::vector<FrameTruth>& train_truths, const MotionEvalOptions& options,
                                 const std::string& checkpoint) {
  PONY_CHECK(model.has_vae(), "pony eval --motion: the model ", checkpoint.empty() ? std::string("given") : checkpoint,
             " has no motion VAE (no vae.* parameters): train stage 2 first");
  PONY_CHECK(options.samples >= 1, "pony eval --motion: --samples ", options.samples, ", expected at least 1");
  PONY_CHECK(options.strength_samples >= 1, "pony eval --motion: strength_samples ", options.strength_samples,
             ", expected at least 1");
  PONY_CHECK(options.render_size >= 32, "pony eval --motion: render size ", options.render_size,
             ", expected at least 32");
  const KeypointRegressor map = fit_motion_map(train_predictions, train_truths, options.ridge);
  const std::vector<MotionWindow> windows = motion_windows(model, iter, root, split, options.frames);
  const int T = int(windows[0].truth.size());
  const int W = int(windows.size());
  const int size = model.config().render.image_size;
  const Perspective& persp = model.perspective();

  MotionEvalResult r;
  r.frames = T;
  r.windows = W;
  r.samples = options.samples;
  r.train_frames = int(train_truths.size());
  r.render_size = options.render_size;
  for (const MotionWindow& w : windows) r.sets.truth.push_back(w.truth);

  // Angle sequences of each generator, then their keypoints on the assigned window.
  Rng rng(options.seed);
  std::vector<Tensor> vae_angles;
  const MotionVAE& vae = model.vae();
  constexpr int kChunk = 16;  // sampled sequences per decoder pass (bounds the tape's memory)
  for (int first = 0; first < options.samples; first += kChunk) {
    const int n = std::min(kChunk, options.samples - first);
    Tape tape;
    NoGradGuard ng;
    const ParamVars pv(tape);
    const Tensor a = sample(pv, vae, n, T, rng, vae.options().sample_scale).value();  // [n,T,20,3]
    for (int i = 0; i < n; ++i) {
      vae_angles.push_back(rows(a, i, 1).reshaped(Shape{T, kNumBones, 3}));
    }
  }
  const AngleConstraints& constraints = model.shape().options().articulation.constraints;
  std::vector<Tensor> random;
  for (int i = 0; i < options.samples; ++i) random.push_back(random_angles(T, constraints, rng));
  for (int i = 0; i < options.samples; ++i) {
    const MotionWindow& w = windows[size_t(i % W)];
    r.sets.vae.push_back(window_keypoints(w, vae_angles[size_t(i)], map, persp, size));
    r.sets.static_pose.push_back(window_keypoints(w, static_angles(T), map, persp, size));
    r.sets.random.push_back(window_keypoints(w, random[size_t(i)], map, persp, size));
  }
  for (const MotionWindow& w : windows) r.sets.recon.push_back(window_keypoints(w, w.recon_angles, map, persp, size));
  r.mcd = motion_chamfer(r.sets.vae, r.sets.truth, "mcd");
  r.mcd_static = motion_chamfer(r.sets.static_pose, r.sets.truth, "mcd_static");
  r.mcd_random = motion_chamfer(r.sets.random, r.sets.truth, "mcd_random");
  r.mcd_recon = motion_chamfer(r.sets.recon, r.sets.truth, "mcd_recon");
  std::vector<Tensor> recon_angles;
  for (const MotionWindow& w : windows) recon_angles.push_back(w.recon_angles);
  r.recon_angles = angle_stats(recon_angles);

  // Motion strength on the mean shape.
  const MeanShape mean = mean_shape(model, iter, T);
  const int n_gen = std::min(options.strength_samples, options.samples);
  const int n_rec = std::min(options.strength_samples, W);
  auto strength_of = [&](const std::vector<Tensor>* angles, int n, bool recon) {
    std::vector<std::vector<cv::Mat>> seqs;
    for (int i = 0; i < n; ++i) {
      const MotionWindow& w = windows[size_t(i % W)];
      const Tensor a = recon ? w.recon_angles : angles ? (*angles)[size_t(i)] : static_angles(T);
      seqs.push_back(render_motion(model, mean, a, w, options.render_size));
    }
    return motion_strength(seqs, options.strength);
  };
  r.strength = strength_of(&vae_angles, n_gen, false);
  r.strength_static = strength_of(nullptr, n_gen, false);
  r.strength_random = strength_of(&random, n_gen, false);
  r.strength_recon = strength_of(nullptr, n_rec, true);
  return r;
}

std::string add_motion_metrics(const std::string& metrics_json, const MotionEvalResult& r,
                               const MotionEvalOptions& options) {
  nlohmann::json j = nlohmann::json::parse(metrics_json);
  PONY_CHECK(j.is_object(), "add_motion_metrics: metrics JSON is not an object");
  j["mcd"] = r.mcd.mcd;
  j["mcd_static"] = r.mcd_static.mcd;
  j["mcd_random"] = r.mcd_random.mcd;
  j["mcd_recon"] = r.mcd_recon.mcd;
  j["motion_strength"] = r.strength.strength;
  j["motion_strength_static"] = r.strength_static.strength;
  j["motion_strength_random"] = r.strength_random.strength;
  j["motion_strength_recon"] = r.strength_recon.strength;
  j["motion_counts"] = {{"samples", r.samples},
                        {"frames", r.frames},
                        {"windows", r.windows},
                        {"train_frames", r.train_frames},
                        {"render_size", r.render_size},
                        {"seed", options.seed},
                        {"top_fraction", options.strength.top_fraction}};
  j["motion_detail"] = {{"vae", {{"chamfer", chamfer_json(r.mcd)}, {"strength", strength_json(r.strength)}}},
                        {"static", {{"chamfer", chamfer_json(r.mcd_static)}, {"strength", strength_json(r.strength_static)}}},
                        {"random", {{"chamfer", chamfer_json(r.mcd_random)}, {"strength", strength_json(r.strength_random)}}},
                        {"recon", {{"chamfer", chamfer_json(r.mcd_recon)}, {"strength", strength_json(r.strength_recon)}}}};
  j["recon_angles"] = nlohmann::json::parse(angle_stats_json(r.recon_angles));
  nlohmann::json& d = j["definitions"];
  if (!d.is_object()) d = nlohmann::json::object();
  d["mcd"] =
      "motion chamfer distance, px^2 of a 256-px crop: 0.5 (mean over test windows of the nearest generated "
      "sequence's keypoint MSE + mean over generated sequences of the nearest test window's), generated joints "
      "posed on the window's reconstructed instance, seen by its predicted cameras, mapped to keypoints";
  d["mcd_static"] = "mcd of the rest pose (all angles zero) held for the whole window";
  d["mcd_random"] = "mcd of angles uniform within the angle constraints, independently per frame";
  d["mcd_recon"] = "mcd of the stage-1 reconstructions of the test windows (one sequence per window)";
  d["recon_angles"] =
      "the stage-1 reconstructions' bone angles per group (8 body bones; the 4 legs' top, middle and foot bones), "
      "per Euler axis x, y, z (x is a leg's sagittal swing): std_deg, the standard deviation over a window's frames, "
      "and mean_abs_deg, the mean |angle|, in degrees, averaged over the group's bones and the windows; for the leg "
      "groups also swing_in_phase_std_deg and swing_anti_phase_std_deg, the standard deviations of (a + b) / 2 and "
      "(a - b) / 2 of the x angles of each left/right pair (front, hind)";
  d["motion_strength"] =
      "mean of the top 5% DIS optical-flow magnitudes between consecutive frames, px at 256x256, of sampled motion "
      "on the mean shape rendered from a fixed predicted camera";
  return j.dump(2) + "\n";
}

}  // namespace pony::eval
