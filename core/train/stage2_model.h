// stage2_model.h: stage 2 of Ponymation as the phase driver's StepModel: the motion VAE trained on
// the frozen stage-1 reconstruction's per-frame predictions (REFERENCE.md sections 0, 7, 9; the
// released code's objective, section 13 item 5).
//
// The model is a PonymationModel built with the VAE (parameters "vae.*"); the phase's trainable
// prefix is "vae", so the reconstruction stays frozen. Because it is frozen, the VAE's inputs and
// the teacher angles of a frame do not change during the phase: prepare_phase() computes them once
// for every training frame, in memory (not on disk: recomputing costs one encoder pass per frame,
// and a disk cache could go stale against the checkpoint), at the phase's first iteration:
//   encoder(frame) -> feat_key, tokens, pose head -> predicted w2c (the selected hypothesis);
//   rest bones: the skeleton estimated once on the base (category) mesh, no deformation;
//   bone inputs [J,In] = vae_bone_inputs(feat_key, tokens, rest bones, w2c);
//   teacher [J,3] = the articulation network's constrained angles on the same inputs.
// (Stage 1 estimates the skeleton per sequence on the deformed instance mesh; using the base mesh
// makes every frame's inputs independent of which window it is drawn in, at the cost of slightly
// different bones once the deformation is on.) With the phase's flip on, mirrored frames are
// cached too.
// One step: B windows of T frames (phase batch and frames) drawn from the run's Rng with the clip
// loader's rules (any start frame, stride 1, a window past the end padded at the front, flipped
// with p = 0.5 when the phase flips) -> encode_decode (eps from the same Rng) -> vae_stage2_loss
// (loss.teacher * MSE + loss.kld * KL). The driver loads no clips (reads_batches() is false).
// Window sampling and eps come from the run's Rng only, so a resumed phase is bit-identical.
// vae.render_losses = true adds the paper's Eq. 8 video terms: the driver then loads clips as in
// stage 1 (reads_batches() is true, no cache), the frozen reconstruction runs on them with the
// VAE's angles in place of the articulation network's (skeleton on the instance mesh, as stage 1),
// and the loss is compute_losses with the rendering terms (mask, dt, rgb, feature, re-weighted by
// the selected hypothesis' probability), arti_reg and artivel_smooth on the VAE's angles, teacher
// (the articulation network on the same inputs) and KL. The frozen parts' own terms (logit,
// deform_reg, campose_smooth, eikonal) are left out: they cannot reach the VAE.
// Shapes: cache rows R = orientations * frames of the split, bone inputs [R,J,In], teacher [R,J,3].
#pragma once
#include <cstdint>
#include <vector>

#include "core/data/clip_loader.h"
#include "core/data/dataset_scan.h"
#include "core/train/ponymation_step.h"

namespace pony::train {

struct Stage2Cache {
  int64_t iter = -1;     // the iteration the inputs were computed at
  int orientations = 1;  // 2 when mirrored frames are cached too
  std::vector<int64_t> first_row;  // [orientations * S]: row of frame 0 of sequence s, index o * S + s
  std::vector<int> length;         // [S] frames per sequence
  Tensor bone_inputs;              // [R,J,In]
  Tensor teacher;                  // [R,J,3] radians
  int64_t row(int orientation, size_t sequence, int frame) const {
    return first_row[size_t(orientation) * length.size() + sequence] + frame;
  }
};

// The stage-2 inputs of `frames` (any B*T rows, each frame independent) under `model`'s frozen
// reconstruction at iteration `iter`, with the rest bones [1,J,2,3] of base_rest_bones().
struct Stage2Inputs {
  Tensor bone_inputs;  // [N,J,In]
  Tensor teacher;      // [N,J,3]
};
Stage2Inputs stage2_inputs(const PonymationModel& model, const FrameBatch& frames, const Tensor& rest_bones,
                           int64_t iter);
// The skeleton's rest bones on the base mesh at iteration `iter` (grid resolution and leg
// attachment follow the schedule): [1,J,2,3].
Tensor base_rest_bones(const PonymationModel& model, int64_t iter);

class Stage2Model : public StepModel {
 public:
  // `index`: the training split the windows come from. Throws pony::Error when
  // train.stage2.trainable names anything but "vae".
  Stage2Model(const config::RunConfig& config, const data::DatasetIndex& index);

  ParamStore& params() override { return model_.params(); }
  bool reads_batches() const override { return render_losses(); }
  // Builds the cache at context().phase_begin (after the driver loaded the stage-1 parameters).
  void prepare_phase() override;
  StepResult step(Tape& tape, const FrameBatch& batch, int64_t iter) override;

  // Fills the cache from the current parameters; `frames_per_pass` frames per forward pass.
  void build_cache(int64_t iter, bool flip, int frames_per_pass = 16);
  const Stage2Cache& cache() const { return cache_; }
  bool render_losses() const { return model_.config().vae.render_losses; }
  PonymationModel& model() { return model_; }

 private:
  StepResult render_step(Tape& tape, const FrameBatch& batch, int64_t iter);

  PonymationModel model_;
  data::DatasetIndex index_;
  std::vector<data::Sample> samples_;
  int samples_frames_ = -1;  // the T samples_ were enumerated for
  Stage2Cache cache_;
};

}  // namespace pony::train
