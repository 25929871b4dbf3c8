// ponymation_step.cpp: the assembled model's forward pass and losses (see ponymation_step.h).
#include "core/train/ponymation_step.h"

#include <algorithm>

#include "autodiff/error.h"
#include "autodiff/ops.h"
#include "autodiff/profile.h"
#include "core/model/leg_swap.h"
#include "core/model/losses.h"
#include "core/model/renderer.h"

namespace pony::train {

namespace {

ViewpointOptions viewpoint_options(const config::RunConfig& c) {
  ViewpointOptions o;
  o.camera_distance = c.pose.camera_distance;
  o.fov_y_deg = c.pose.fov_y_deg;
  for (int i = 0; i < 3; ++i) o.translation_limit[i] = c.pose.translation_limit[size_t(i)];
  o.rot_temp_scalar = c.pose.rot_temp_scalar;
  o.temperature_scale = c.schedule.temperature_scale;
  o.uniform_until = c.schedule.uniform_hypotheses_until;
  o.best_start = c.schedule.best_hypothesis_start;
  o.best_ramp = c.schedule.best_hypothesis_ramp;
  o.best_cap = c.pose.best_hypothesis_cap;
  return o;
}

// An [N,S,S,C] 8-bit buffer's frame n as an OpenCV image (RGB or grey).
cv::Mat frame_image(const std::vector<uint8_t>& buffer, int n, int size, int channels) {
  cv::Mat m(size, size, channels == 3 ? CV_8UC3 : CV_8UC1);
  const size_t bytes = size_t(size) * size * channels;
  std::copy(buffer.begin() + ptrdiff_t(bytes * n), buffer.begin() + ptrdiff_t(bytes * (n + 1)), m.data);
  return m;
}

cv::Mat input_image(const Tensor& rgb, int n, int size) {
  cv::Mat m(size, size, CV_8UC3);
  const real* p = rgb.data() + int64_t(n) * size * size * 3;
  for (int64_t i = 0; i < int64_t(size) * size * 3; ++i)
    m.data[i] = uint8_t(std::clamp(double(p[i]) * 255.0 + 0.5, 0.0, 255.0));
  return m;
}

}  // namespace

PonymationModel::PonymationModel(const config::RunConfig& config, bool dino_tokens, bool with_vae)
    : config_(config), viewpoint_options_(viewpoint_options(config)), init_rng_(config.train.seed) {
  config::validate(config_);
  perspective_.fov_y_deg = config_.pose.fov_y_deg;
  // Registration order fixes the parameter layout (and the seeded initial values).
  encoder_ = std::make_unique<Encoder>(store_, config_.encoder, config_.render.image_size, dino_tokens, init_rng_,
                                       config_.pose.mirror_equivariant);
  shape_ = std::make_unique<ShapeModel>(store_, shape_model_options(config_), init_rng_);
  appearance_ = std::make_unique<Appearance>(store_, appearance_options(config_), init_rng_);
  if (with_vae) vae_ = std::make_unique<MotionVAE>(store_.scope("vae"), motion_vae_options(config_), init_rng_);
  store_.finalize();
}

const MotionVAE& PonymationModel::vae() const {
  PONY_CHECK(vae_ != nullptr, "model: this model has no motion VAE (it was not trained with stage 2)");
  return *vae_;
}

Reconstruction PonymationModel::reconstruct(Tape& tape, const FrameBatch& batch, int64_t iter, bool training,
                                            const ArticulateFn& articulate, const AdjustCameraFn& adjust_camera) {
  PONY_CHECK(batch.H == config_.render.image_size && batch.W == config_.render.image_size, "model: frames are ",
             batch.W, "x", batch.H, ", the config renders ", config_.render.image_size, "x",
             config_.render.image_size, " (render.image_size)");
  const ParamVars pv(tape);
  Reconstruction r;
  // Parts for the step profile (autodiff/profile.h); render() splits raster from shading itself.
  profile::PartScope part(profile::Part::kEncoder);
  r.encoder = encode(pv, *encoder_, batch);
  part.switch_to(profile::Part::kViewpoint);
  Rng* rng = context().rng;
  // Only MagicPony-style pretraining explores hypotheses; stage 1 and inference take argmax.
  const bool explore = training && rng && config_.pose.explore_in_pretrain && context().phase == "pretrain";
  HypothesisDraw draw;
  if (explore) {
    draw.rng = rng;
    draw.offset = context().batch_offset * batch.T;
    draw.total = context().global_batch * batch.T;
  }
  r.viewpoint = predict_viewpoint(r.encoder.pose_raw, iter, viewpoint_options_, draw);
  if (adjust_camera) r.viewpoint.w2c = adjust_camera(r.viewpoint.w2c);
  part.switch_to(profile::Part::kSdf);
  const double jitter = training && rng ? shape_->base.sample_jitter(*rng) : 0.0;
  r.base = shape_->base.extract(pv, shape_->grid_resolution(iter), jitter);
  part.switch_to(profile::Part::kDeform);
  AdjustAnglesFn swap_legs;
  if (config_.articulation.leg_swap && batch.mask.numel() > 0)
    swap_legs = [&](Var angles, const Tensor& instance, const PosingState& st) {
      r.leg_swaps = choose_leg_swaps(angles.value(), instance, st, r.base.faces, r.viewpoint.w2c.value(),
                                     perspective_, batch, config_.render);
      return swap_leg_pairs(angles, r.leg_swaps);
    };
  r.meshes = shape_forward(pv, *shape_, r.base, r.encoder, r.viewpoint.w2c, perspective_, batch.B, batch.T, iter,
                           nullptr, articulate, swap_legs);
  part.switch_to(profile::Part::kRaster);
  r.render = render(pv, *appearance_, r.meshes.posed, r.base, r.viewpoint.w2c, r.encoder.feat_out, config_.render,
                    perspective_);
  return r;
}

StepResult PonymationModel::step(Tape& tape, const FrameBatch& batch, int64_t iter) {
  const ParamVars pv(tape);
  Reconstruction r = reconstruct(tape, batch, iter, true);

  profile::PartScope part(profile::Part::kLosses);
  LossInputs in;
  in.batch = &batch;
  in.render = &r.render;
  // The selected hypothesis' probability re-weights the reconstruction terms (detached).
  const int64_t N = batch.frames();
  in.p_selected = r.viewpoint.selected_probabilities();
  in.selected_logit = r.viewpoint.selected_logit;
  in.angles = r.meshes.angles;
  in.deformation = iter >= config_.schedule.deform_iter ? r.meshes.deformation : Var{};
  in.pose6 = batch.T > 1 ? r.viewpoint.pose6 : Var{};
  Rng* rng = context().rng;
  if (config_.loss.eikonal > 0 && rng) {
    part.switch_to(profile::Part::kSdf);  // the eikonal term is SDF MLP work (its gradient queries)
    in.eikonal = shape_->base.eikonal(pv, r.base, *rng);
    part.switch_to(profile::Part::kLosses);
  }
  LossOptions lo;
  lo.arti_reg_on = iter >= config_.schedule.arti_reg_iter;
  const LossResult losses = compute_losses(in, config_.loss, lo);

  StepResult out;
  out.total = losses.total;
  out.terms = losses.terms;
  // Logged only (not in the total): the fraction of frames whose front or hind pair was swapped.
  if (r.leg_swaps.numel() > 0) {
    double front = 0, hind = 0;
    for (int64_t n = 0; n < N; ++n) front += double(r.leg_swaps[n * 2]), hind += double(r.leg_swaps[n * 2 + 1]);
    out.terms.emplace_back("leg_swap_front", front / double(N));
    out.terms.emplace_back("leg_swap_hind", hind / double(N));
  }
  part.switch_to(profile::Part::kOther);
  if (context().want_vis) {
    const int size = batch.H;
    const RenderVis v = render_vis(*appearance_, r.meshes.posed.value(), r.base.vertices.value(), r.base.faces,
                                   r.viewpoint.w2c.value(), r.encoder.feat_out.value(), config_.render, perspective_);
    const int frames = int(std::min<int64_t>(N, 2));
    for (int n = 0; n < frames; ++n) {
      const std::string f = " f" + std::to_string(n);
      out.vis.push_back({input_image(batch.rgb, n, size), "input" + f});
      out.vis.push_back({frame_image(v.rgb, n, size, 3), "rgb" + f});
      out.vis.push_back({frame_image(v.mask, n, size, 3), "mask" + f});
      out.vis.push_back({frame_image(v.feat, n, size, 3), "feat 0-2" + f});
      out.vis.push_back({frame_image(v.side, n, size, 3), "side" + f});
    }
  }
  return out;
}

}  // namespace pony::train
