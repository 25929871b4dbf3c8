// run_config.h: the whole configuration of a Ponymation run (model, losses, schedule, training),
// its JSON form, and the named presets (`paper`, `cpu`, `tiny`).
//
// The defaults are the reference's numbers (REFERENCE.md; the `paper` preset is the defaults).
// A preset or user file is a partial JSON object laid over the defaults: every key must name a
// field (unknown keys are errors naming the full path, e.g. "model.sdf.widht"), and a value of
// the wrong type is an error naming the field. Iteration gates are in iterations of their phase,
// so a preset scales them together with the phase lengths.
#pragma once
#include <array>
#include <cstdint>
#include <map>
#include <string>
#include <vector>

namespace pony::config {

struct SdfConfig {
  int grid_res = 256;          // fine tet grid (the reference's "res"; our tetgrid.h convention)
  int grid_res_coarse = 128;   // used before schedule.fine_grid_iter
  double spatial_scale = 7;    // the grid spans [-s/2, s/2]^3
  double jitter = 0.05;        // grid jitter, times spatial_scale, training only
  int width = 256;
  int hidden_layers = 4;       // bias-free 256->256 layers after the biased in_layer
  int frequencies = 8;
  bool symmetric = true;
  bool ellipsoid_prior = true;
};

struct FieldConfig {  // a coordinate MLP (deformation, texture, feature field)
  int width = 256;
  int layers = 5;       // layers after the in_layer, output layer included
  int frequencies = 10;
  bool symmetric = true;
};

struct EncoderConfig {
  std::string kind = "auto";  // "dino" (frozen ViT-S/8, needs weights), "conv" (learned, feat16+RGB), "auto"
  std::string dino_weights;   // safetensors file (kind dino/auto)
  int feature_dim = 256;      // feat_out / feat_key
  int token_dim = 384;        // channels of the token maps (patch_out, patch_key)
  int token_grid = 32;        // token map side (image_size / 8)
  int conv_width = 64;        // base width of the learned conv encoder
};

struct PoseConfig {
  int hypotheses = 4;
  double rot_temp_scalar = 2;  // Ponymation 2, MagicPony 1
  double camera_distance = 10;
  double fov_y_deg = 25;
  std::array<double, 3> translation_limit{0.2, 0.2, 0.5};  // times tan(fov/2) * distance
  // MagicPony's rand_campos in the pretrain phase: random hypotheses for a falling share of the
  // frames, so every hypothesis learns its logit (schedule.best_hypothesis_*). Stage 1 takes argmax,
  // as Ponymation does.
  bool explore_in_pretrain = true;
  double best_hypothesis_cap = 0.8;  // the largest share of frames that take argmax while exploring
  // Not in the reference (see encoder.h): the pose head also reads the mirrored image, so that a
  // mirrored image gets the mirrored pose exactly and one side's views cannot explain the other's.
  bool mirror_equivariant = false;
};

struct SkeletonConfig {
  int bones = 20;
  std::array<int, 4> legs_to_body{2, 7, 7, 2};
  bool extra_constraints = false;  // horse training configs: false; test configs: true
};

struct ArticulationConfig {
  int dim = 256;
  int blocks = 4;
  int heads = 8;
  int mlp_dim = 512;
  int position_frequencies = 8;
  int image_tokens = 0;  // M x M image tokens in the attention (ours; 0: the reference's bone tokens only)
  bool leg_swap = false;  // the leg-swap hypotheses (ours, core/model/leg_swap.h; false: the reference)
};

struct RenderConfig {
  int image_size = 256;
  int spp = 1;
  std::string mask = "soft";  // "soft" (SoftRas silhouette) or "antialias"
  double soft_sigma = 1e-4;
};

struct LossWeights {
  double mask = 10, mask_dt = 0, mask_inv_dt = 100, rgb = 1, feature = 10, feature_in_logit = 50;
  double logit = 1, eikonal = 0.01, arti_reg = 0.1, deform_reg = 10;
  double artivel_smooth = 1, campose_smooth = 1;
  double teacher = 100, kld = 0.001;
};

// Iteration gates of the pretrain phase (REFERENCE.md section 10), in pretrain iterations.
struct Schedule {
  int64_t uniform_hypotheses_until = 2000;  // uniform until here, learned by twice this
  int64_t articulation_iter = 10000;
  int64_t attach_legs_iter = 60000;
  int64_t arti_reg_iter = 60000;
  int64_t deform_iter = 90000;
  int64_t fine_grid_iter = 100000;
  int64_t temperature_scale = 1000;  // tau = 1 / clip(iter / scale / rot_temp_scalar, 1, 100)
  int64_t best_hypothesis_start = 6000;  // exploring: the argmax share ramps from here ...
  int64_t best_hypothesis_ramp = 2000;   // ... over this many iterations, to pose.best_hypothesis_cap
};

struct PhaseConfig {
  int64_t iterations = 140000;
  int batch = 10;      // images (pretrain) or sequences (stage 1, stage 2)
  int frames = 1;      // T
  double lr = 1e-4;
  bool flip = false;
  std::string trainable = "all";  // stage1: "all" (the paper) or "articulation" (the released code)
  // Learning rates of their own for the parameters under a name prefix ({"articulation": 1e-3});
  // the rest train at lr. Not in the reference (one lr for everything); empty by default.
  std::map<std::string, double> lr_groups;
};

struct TrainConfig {
  uint64_t seed = 0;
  int threads = 0;  // 0: the machine (or PONY_THREADS)
  int log_every = 10;
  int vis_every = 500;
  int checkpoint_every = 5000;
  int keep_checkpoints = 2;
  PhaseConfig pretrain{140000, 10, 1, 1e-4, false, "all", {}};
  PhaseConfig stage1{140000, 1, 10, 1e-4, true, "all", {}};
  PhaseConfig stage2{220000, 20, 10, 1e-4, true, "vae", {}};
};

struct VaeConfig {
  int latent_dim = 256;
  int layers = 4;
  int heads = 4;
  int ff_dim = 1024;
  double sample_scale = 1.5;
  // Stage 2 with the paper's rendering losses (Eq. 8) beside teacher and KL; false is the released
  // code (no rendering, inputs cached per frame).
  bool render_losses = false;
};

struct RunConfig {
  std::string preset = "paper";
  SdfConfig sdf;
  FieldConfig deform{256, 5, 10, true};
  FieldConfig texture{256, 8, 10, true};
  FieldConfig feature_field{256, 5, 8, false};
  int light_layers = 5;
  EncoderConfig encoder;
  PoseConfig pose;
  SkeletonConfig skeleton;
  ArticulationConfig articulation;
  VaeConfig vae;
  RenderConfig render;
  LossWeights loss;
  Schedule schedule;
  TrainConfig train;
};

// Presets by name ("paper", "cpu", "tiny"); throws pony::Error listing the known names.
RunConfig preset_config(const std::string& name);
const std::vector<std::string>& preset_names();
// Lays a JSON object over `base` (keys starting with "//" are comments); `origin` names the source in errors (a file name or "preset cpu").
// A top-level "preset" key starts from that preset instead of `base`.
RunConfig apply_json(const RunConfig& base, const std::string& json_text, const std::string& origin);
RunConfig load_config_file(const std::string& path);  // over the paper defaults
// The full configuration as JSON (every field), as written to a run's config.json.
std::string to_json(const RunConfig& config);
// Consistency checks (positive sizes, known enum strings, ...): throws naming the field.
void validate(const RunConfig& config);

}  // namespace pony::config
