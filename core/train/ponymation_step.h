// ponymation_step.h: the Ponymation reconstruction model assembled from its parts (core/model),
// as the StepModel the phase driver trains (pretrain and stage 1).
//
// One step, N = B*T frames (DESIGN.md "one training step"):
//   encoder(batch) -> tokens, feat_key, feat_out, pose_raw
//   predict_viewpoint(pose_raw, iter) -> w2c of the selected hypothesis, its probability and logit
//   base shape: SDF on the tet grid (jittered while training) -> DMTet mesh
//   shape_forward: averaged deformation, skeleton, articulation (from schedule gates), LBS;
//     with articulation.leg_swap, the network's angles take the leg-swap hypothesis that best
//     explains each frame's mask (core/model/leg_swap.h), in training and in prediction alike
//   render: rasterize, texture/feature fields on covered pixels, diffuse shading, soft mask
//   compute_losses: REFERENCE.md section 9 with the config's weights and the schedule's gates
// Parameters live in one store under "encoder", "sdf", "deform", "articulation", "texture",
// "feature_field" and "light", and, for stage 2 and inference (with_vae), the motion VAE under
// "vae" (registered last, so the reconstruction parameters keep their layout and initial values). Stage 1 with train.stage1.trainable = "articulation" trains only
// the articulation network (the released code); "all" trains everything (the paper).
#pragma once
#include <cstdint>
#include <functional>
#include <memory>

#include "core/config/run_config.h"
#include "core/model/appearance.h"
#include "core/model/encoder.h"
#include "core/model/motion_vae.h"
#include "core/model/shape_model.h"
#include "core/model/viewpoint.h"
#include "core/train/phase_driver.h"
#include "render/camera.h"

namespace pony::train {

using AdjustCameraFn = std::function<Var(Var w2c)>;

// What one forward pass produced (for evaluation and visualisation), without the losses.
struct Reconstruction {
  EncoderOutput encoder;
  Viewpoint viewpoint;
  BaseMesh base;
  PosedMeshes meshes;
  RenderOutput render;
  Tensor leg_swaps;  // [N,2] (front, hind) with articulation.leg_swap once the network runs; else empty
};

class PonymationModel : public StepModel {
 public:
  // dino_tokens: the data carries cached frozen-ViT tokens (FrameBatch.tokens); decides the
  // encoder kind when config.encoder.kind is "auto".
  // with_vae: also the stage-2 motion VAE (motion_vae_options(config)) under "vae".
  PonymationModel(const config::RunConfig& config, bool dino_tokens, bool with_vae = false);

  ParamStore& params() override { return store_; }
  StepResult step(Tape& tape, const FrameBatch& batch, int64_t iter) override;

  // The forward pass alone; `training` jitters the grid (with the context's RNG). `articulate`, if
  // given, supplies the bone angles instead of the articulation network (shape_forward);
  // `adjust_camera`, if given, maps the selected hypothesis' w2c [N,4,4] to the one used from
  // there on (the fit of predict_frames.h).
  Reconstruction reconstruct(Tape& tape, const FrameBatch& batch, int64_t iter, bool training,
                             const ArticulateFn& articulate = nullptr, const AdjustCameraFn& adjust_camera = nullptr);

  const config::RunConfig& config() const { return config_; }
  const Perspective& perspective() const { return perspective_; }
  const ViewpointOptions& viewpoint_config() const { return viewpoint_options_; }
  bool has_vae() const { return vae_ != nullptr; }
  const MotionVAE& vae() const;  // throws unless has_vae()
  const Encoder& encoder() const { return *encoder_; }
  const ShapeModel& shape() const { return *shape_; }
  const Appearance& appearance() const { return *appearance_; }

 private:
  config::RunConfig config_;
  Perspective perspective_;
  ViewpointOptions viewpoint_options_;
  Rng init_rng_;
  ParamStore store_;
  std::unique_ptr<Encoder> encoder_;
  std::unique_ptr<ShapeModel> shape_;
  std::unique_ptr<Appearance> appearance_;
  std::unique_ptr<MotionVAE> vae_;
};

}  // namespace pony::train
