// predict_frames.cpp: model loading, per-frame predictions for evaluation and the per-frame
// angle fit of the articulation-headroom diagnostic (predict_frames.h).
#include "core/train/predict_frames.h"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <optional>

#include "autodiff/error.h"
#include "autodiff/ops.h"
#include "core/config/run_config.h"
#include "core/data/clip_loader.h"
#include "core/data/dataset_scan.h"
#include "core/eval/azimuth.h"
#include "core/model/losses.h"
#include "core/train/checkpoints.h"
#include "core/train/stack_clips.h"
#include "nn/checkpoint.h"
#include "nn/optim.h"
#include "nn/params.h"
#include "nn/safetensors.h"
#include "render/skeleton.h"
#include "render/skeleton_angles.h"

namespace pony::train {

namespace fs = std::filesystem;

LoadedModel load_model(const fs::path& path) {
  LoadedModel out;
  out.checkpoint = resolve_checkpoint(path);
  const CheckpointState state = read_checkpoint_state(out.checkpoint.string());
  PONY_CHECK(!state.config.empty(), "checkpoint ", out.checkpoint.string(), " holds no config");
  const config::RunConfig cfg = config::apply_json(config::RunConfig{}, state.config, out.checkpoint.string());
  // A checkpoint from stage 2 on also holds the motion VAE ("vae.*" tensors).
  const SafeTensors file = SafeTensors::load(out.checkpoint.string());
  const bool with_vae = std::any_of(file.entries().begin(), file.entries().end(),
                                    [](const SafeTensorEntry& e) { return e.name.rfind("vae.", 0) == 0; });
  out.model = std::make_unique<PonymationModel>(cfg, false, with_vae);
  load_checkpoint(out.checkpoint.string(), out.model->params());
  out.iter = state.iteration;
  return out;
}

namespace {

// p_cam = R p + t of a row-major 4x4 w2c.
void to_camera(const real* w2c, const real* p, float* out) {
  for (int i = 0; i < 3; ++i)
    out[i] = float(w2c[i * 4] * p[0] + w2c[i * 4 + 1] * p[1] + w2c[i * 4 + 2] * p[2] + w2c[i * 4 + 3]);
}

// The frames `rows` of a batch as a batch of single frames (B = rows.size(), T = 1).
FrameBatch select_frames(const FrameBatch& in, const std::vector<int64_t>& rows) {
  FrameBatch out;
  out.B = int(rows.size());
  out.T = 1;
  out.H = in.H;
  out.W = in.W;
  auto pick = [&](const Tensor& t) {
    if (t.numel() == 0) return Tensor();
    Shape s = t.shape();
    const int64_t per = t.numel() / s[0];
    s.dims[0] = int64_t(rows.size());
    Tensor r(s);
    for (size_t i = 0; i < rows.size(); ++i)
      std::copy(t.data() + rows[i] * per, t.data() + (rows[i] + 1) * per, r.data() + int64_t(i) * per);
    return r;
  };
  out.rgb = pick(in.rgb);
  out.mask = pick(in.mask);
  out.dt = pick(in.dt);
  out.valid = pick(in.valid);
  out.feat = pick(in.feat);
  out.tokens = pick(in.tokens);
  return out;
}

}  // namespace

Tensor raw_from_angles(const Tensor& angles, const AngleConstraints& constraints) {
  const Tensor scale = angle_constraint_scale(constraints);
  Tensor raw(angles.shape());
  const int64_t per = scale.numel();
  for (int64_t i = 0; i < angles.numel(); ++i) {
    const double s = double(scale.data()[i % per]);
    const double u = s != 0 ? std::clamp(double(angles.data()[i]) / s, -0.999, 0.999) : 0.0;
    raw.data()[i] = real(std::atanh(u) / 0.1);
  }
  return raw;
}

Var correct_camera(Var w2c, Var correction) {
  PONY_CHECK(w2c.valid() && w2c.ndim() == 3 && w2c.shape()[1] == 4 && w2c.shape()[2] == 4,
             "correct_camera: w2c ", w2c.valid() ? w2c.shape().str() : std::string("(empty)"), ", expected [N,4,4]");
  const int64_t N = w2c.shape()[0];
  PONY_CHECK(correction.valid() && correction.shape() == Shape({N, 6}), "correct_camera: correction ",
             correction.valid() ? correction.shape().str() : std::string("(empty)"), ", expected [", N, ",6]");
  const Var top = slice(w2c, 1, 0, 3);  // [N,3,4]
  const Var rotation = matmul(slice(top, 2, 0, 3), euler_xyz_to_matrix(slice(correction, 1, 0, 3)));
  const Var translation = add(slice(top, 2, 3, 4), reshape(slice(correction, 1, 3, 6), {N, 3, 1}));
  return concat({concat({rotation, translation}, 2), slice(w2c, 1, 3, 4)}, 1);
}

AngleFit fit_bone_angles(PonymationModel& model, int64_t iter, const FrameBatch& frames, const Tensor& raw_start,
                         int steps, double lr, double camera_lr) {
  const int64_t N = frames.frames();
  PONY_CHECK(raw_start.shape() == Shape({N, kNumBones, 3}), "fit_bone_angles: raw angles ",
             raw_start.shape().str(), ", expected [", N, ",", kNumBones, ",3]");
  PONY_CHECK(steps >= 0 && lr > 0 && camera_lr >= 0, "fit_bone_angles: steps ", steps, ", lr ", lr,
             " and camera_lr ", camera_lr, " must be >= 0, positive and >= 0");
  // Only the angles need a gradient: the model's parameters are bound as constants meanwhile,
  // and trainable again afterwards, also when a step throws.
  struct FreezeAll {
    ParamStore& store;
    std::vector<Param*> trainable;
    explicit FreezeAll(ParamStore& s) : store(s) {
      for (Param* p : store.under(""))
        if (!p->frozen()) trainable.push_back(p);
      store.freeze("");
    }
    ~FreezeAll() {
      for (Param* p : trainable) store.unfreeze(p->name());
    }
  } freeze_all(model.params());
  const AngleConstraints constraints = model.shape().articulation.options().constraints;
  Tensor p_selected(Shape{N});
  std::fill_n(p_selected.data(), N, real(0.25));  // 4 p = 1: every frame counts as it is
  // The raw angles are the one parameter of a store of their own, stepped by nn's Adam (PyTorch's
  // defaults: betas 0.9, 0.999, eps 1e-8). The last step's loss is measured after it.
  // The camera corrections, when fitted, are a second parameter with a group of their own.
  ParamStore angles;
  Param& raw = angles.add("raw", raw_start);
  Param* camera = camera_lr > 0 ? &angles.add("camera", Tensor(Shape{N, 6})) : nullptr;
  angles.finalize();
  std::vector<ParamGroup> groups;
  if (camera) groups.push_back({"camera", camera_lr, std::nullopt});
  Adam adam(angles, {.lr = lr}, groups);
  AngleFit fit;
  for (int step = 1; step <= steps + 1; ++step) {
    Tape tape;
    Var leaf = angles.bind(tape, raw);
    AdjustCameraFn fit_camera;
    if (camera) fit_camera = [&](Var w2c) { return correct_camera(w2c, angles.bind(tape, *camera)); };
    const Reconstruction r = model.reconstruct(
        tape, frames, iter, false, [&](const PosingState&) { return constrain_bone_angles(leaf, constraints); },
        fit_camera);
    LossInputs in;
    in.batch = &frames;
    in.render = &r.render;
    in.p_selected = p_selected;
    const LossResult losses = compute_losses(in, model.config().loss);
    const double loss = double(losses.total.value().item());
    if (step == 1) fit.first_loss = loss;
    fit.last_loss = loss;
    if (step > steps) break;
    adam.zero_grad();
    tape.backward(losses.total);
    adam.step();
  }
  fit.raw = raw.value_tensor();
  if (camera) fit.camera = camera->value_tensor();
  return fit;
}

std::vector<eval::FramePrediction> predict_split(PonymationModel& model, int64_t iter, const fs::path& root,
                                                 const std::string& split, const PredictOptions& options) {
  const int batch = options.batch;
  PONY_CHECK(batch >= 1, "predict_split: batch must be at least 1");
  PONY_CHECK(options.fit_angle_steps >= 0 && options.fit_angle_lr > 0 && options.fit_camera_lr >= 0,
             "predict_split: fit_angle_steps must be >= 0, fit_angle_lr positive and fit_camera_lr >= 0");
  data::ScanOptions so;
  so.features_optional = true;
  const data::DatasetIndex index = data::scan_dataset(root, split, so);
  const int size = model.config().render.image_size;
  data::LoaderOptions lo;
  lo.frames = 2;  // the loader never starts a window at a sequence's last frame (REFERENCE 1.2)
  lo.image_size = size;
  lo.shuffle = false;
  lo.flip = false;
  lo.threads = 0;

  // Frame f of a sequence is row 1 of the window starting at f - 1 (row 0 of the one at 0 for f = 0).
  struct Job {
    size_t sequence;
    int start, row;
  };
  std::vector<Job> jobs;
  for (size_t s = 0; s < index.sequences.size(); ++s)
    for (int f = 0; f < int(index.sequences[s].frames.size()); ++f) jobs.push_back({s, std::max(0, f - 1), f == 0 ? 0 : 1});

  std::vector<eval::FramePrediction> out;
  for (size_t first = 0; first < jobs.size(); first += size_t(batch)) {
    const size_t count = std::min(jobs.size() - first, size_t(batch));
    std::vector<data::Clip> clips;
    std::vector<int64_t> rows;
    for (size_t k = 0; k < count; ++k) {
      const Job& j = jobs[first + k];
      clips.push_back(data::load_clip(index, data::Sample{j.sequence, j.start}, lo, false));
      rows.push_back(int64_t(k) * 2 + j.row);
    }
    const FrameBatch fb = select_frames(stack_clips(clips), rows);
    Tensor fitted, fitted_camera;
    if (options.fit_angle_steps > 0) {
      Tensor start;
      {
        Tape tape;
        NoGradGuard ng;
        const Reconstruction r0 = model.reconstruct(tape, fb, iter, false);
        const AngleConstraints c = model.shape().articulation.options().constraints;
        start = r0.meshes.angles.valid() ? raw_from_angles(r0.meshes.angles.value(), c)
                                         : Tensor::zeros(Shape{fb.frames(), kNumBones, 3});
      }
      AngleFit fit = fit_bone_angles(model, iter, fb, start, options.fit_angle_steps, options.fit_angle_lr,
                                     options.fit_camera_lr);
      fitted = std::move(fit.raw);
      fitted_camera = std::move(fit.camera);
    }
    Tape tape;
    NoGradGuard ng;
    ArticulateFn use_fitted;
    if (fitted.numel() > 0)
      use_fitted = [&](const PosingState&) {
        return constrain_bone_angles(tape.constant(fitted), model.shape().articulation.options().constraints);
      };
    AdjustCameraFn use_fitted_camera;
    if (fitted_camera.numel() > 0)
      use_fitted_camera = [&](Var w2c) { return correct_camera(w2c, tape.constant(fitted_camera)); };
    const Reconstruction r = model.reconstruct(tape, fb, iter, false, use_fitted, use_fitted_camera);
    const Tensor posed = r.meshes.posed.value(), w2c = r.viewpoint.w2c.value(), mask = r.render.mask.value();
    const Tensor bones = r.meshes.bones.value();
    const Tensor angles = r.meshes.angles.valid() ? r.meshes.angles.value() : Tensor();
    const int64_t V = posed.shape()[1], J = bones.shape()[1];
    for (size_t k = 0; k < count; ++k) {
      const data::Clip& c = clips[k];
      const size_t row = size_t(rows[k] % 2);
      eval::FramePrediction p;
      p.sequence = c.sequence;
      p.frame = c.ground_truth.at(row) ? c.ground_truth[row]->frame : c.boxes.at(row).frame_id;
      const real* m = w2c.data() + int64_t(k) * 16;
      p.vertices_cam.resize(size_t(V) * 3);
      for (int64_t v = 0; v < V; ++v) to_camera(m, posed.data() + (int64_t(k) * V + v) * 3, &p.vertices_cam[size_t(v) * 3]);
      p.faces = r.base.faces;
      p.fov_y_deg = model.perspective().fov_y_deg;
      // Predictions are stated at the dataset's resolution (the camera is the same, only the pixel
      // grid differs). A model that renders smaller (the cpu preset's 128 on 256 data) leaves
      // the mask empty, so that the metrics render its mesh at the ground truth's resolution
      // rather than compare masks resampled from a coarser grid.
      p.image_size = index.image_size > 0 ? index.image_size : size;
      if (p.image_size == size) {
        p.mask = cv::Mat(size, size, CV_8UC1);
        for (int64_t i = 0; i < int64_t(size) * size; ++i)
          p.mask.data[i] = uint8_t(std::clamp(double(mask[int64_t(k) * size * size + i]) * 255.0 + 0.5, 0.0, 255.0));
      }
      p.joints_cam.resize(size_t(J) * 3);
      for (int64_t j = 0; j < J; ++j) {
        const real* b = bones.data() + (int64_t(k) * J + j) * 6;
        const real mid[3] = {real(0.5) * (b[0] + b[3]), real(0.5) * (b[1] + b[4]), real(0.5) * (b[2] + b[5])};
        to_camera(m, mid, &p.joints_cam[size_t(j) * 3]);
      }
      Eigen::Matrix3d R;
      Eigen::Vector3d t;
      for (int i = 0; i < 3; ++i) {
        for (int j = 0; j < 3; ++j) R(i, j) = double(m[i * 4 + j]);
        t[i] = double(m[i * 4 + 3]);
      }
      p.azimuth_deg = eval::azimuth_from_object_pose(R, t);
      if (angles.numel() > 0) {
        const int64_t per = angles.numel() / angles.shape()[0];
        p.angles.assign(angles.data() + int64_t(k) * per, angles.data() + int64_t(k + 1) * per);
      }
      out.push_back(std::move(p));
    }
  }
  return out;
}

}  // namespace pony::train
