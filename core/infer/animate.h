// animate.h: one image -> a 4D animation (REFERENCE.md section 12, `pony animate`): the trained
// model reconstructs the animal in the image (instance shape, texture, light, viewpoint, pose),
// optionally fine-tunes its texture field on the image, samples motion from the motion VAE, poses
// the reconstructed instance with it and writes animation.glb, animation.mp4, frames/*.png and
// animate.json.
//
// Input. The image is taken as already cropped around the animal (as the dataset crops are),
// unless a box (x0, y0, w, h in image pixels; outside the image is black) says where the crop
// is; the crop is resized to the model's S x S (a non-square crop is stretched). The conv encoder
// reads feat16 maps beside the RGB: they come from --features (a feat16 PNG of the same region
// as the image, any resolution), else from the sibling file <prefix>_feat16.png of an
// <prefix>_rgb.* image (the dataset layout), else every channel holds the background value
// 127/255 ("neutral": the encoder then sees no part features, and says so). The mask only
// selects the pixels of the fine-tuning loss (the forward pass does not read it); without one,
// the model's own rendered mask of the first pass (> 0.5) stands in for it.
//
// Shapes: S = the model's render.image_size; V vertices, J = 20 bones, T frames.
//   base_vertices, instance, posed [V,3]; w2c [1,4,4] (OpenGL camera of the selected hypothesis);
//   feat_out [1,F]; light [1,5]; weights [V,J]; angles [T,J,3] radians; rendered mask [S,S],
//   rgb [S,S,3] in [0,1].
// Fine-tuning (the paper: 100 iterations of the texture field only, under 10 s) runs Adam on the
// "texture.*" parameters alone, every other parameter frozen for its duration, against the
// rgb loss mean((albedo * shading - image)^2) over the pixels the reconstruction covers inside
// the mask. The G-buffer (canonical points, per-pixel conditioning and shading, at spp 1) is
// fixed, so each iteration runs the texture MLP only, as nothing else changes.
// Motion: T <= the VAE's training window (train.stage2.frames): one sample of T frames;
// longer: chain_samples with windows of that length, overlap 2, cut to T. Seeded by `seed`.
// Rigid pose: every frame keeps the image's viewpoint. Video: T frames through the input camera,
// then `turntable_frames` through a camera orbiting the animal once about the vertical axis
// through its centroid (the motion loops), all rendered with per-vertex colours (the texture
// field at the base vertices, as the glb carries them), the predicted light, supersampled 2x2,
// over a grey background. The PNG frames are the input-camera frames.
// glb: the instance rest mesh, its skeleton and weights, the T frames of angles at `fps`; the
// root carries the image's rotation and translation (camera distance removed), so a viewer
// looking down -z sees the animal as in the image.
// Outputs are each written atomically; animate.json is written last and lists them.
#pragma once
#include <array>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <map>
#include <opencv2/core.hpp>
#include <optional>
#include <string>
#include <vector>

#include "core/infer/motion_export.h"
#include "core/train/ponymation_step.h"

namespace pony::infer {

struct AnimateInputs {
  std::filesystem::path image;
  std::optional<std::filesystem::path> mask;      // same size as the image
  std::optional<std::filesystem::path> features;  // feat16 PNG (6 tiles along the width)
  std::optional<std::array<double, 4>> box;       // crop x0, y0, w, h in image pixels
};

// The model's input frame (B = T = 1) built from the files. mask holds the file's mask when
// there is one (has_mask), else zeros for the caller to estimate (use_rendered_mask); dt is zero
// and valid one (no loss reads them).
struct ImageFrame {
  FrameBatch batch;
  bool has_mask = false;
  std::string features_source;  // "file", "sibling" or "neutral"
  std::filesystem::path features_path;
};
// Throws pony::Error naming the file for a missing or undecodable image, mask or feature file,
// a mask whose size differs from the image's, a feature image that is not 6 tiles wide, or an
// empty box.
ImageFrame load_image_frame(const AnimateInputs& in, int size);

struct ImageReconstruction {
  Tensor base_vertices;  // [V,3]
  RiggedMesh instance;   // the rest mesh after the instance deformation, rigged (motion_export.h)
  Tensor posed;          // [V,3] with the image's articulation
  Tensor w2c;            // [1,4,4]
  Tensor feat_out;       // [1,F]
  Tensor light;          // [1,5]
  Tensor mask;           // [S,S] rendered
  Tensor rgb;            // [S,S,3] rendered
};
// No gradient. The frame's mask is not read.
ImageReconstruction reconstruct_image(train::PonymationModel& model, int64_t iter, const FrameBatch& frame);

// The rendered mask > 0.5 as the frame's mask (1 / 0), for frames without one.
void use_rendered_mask(FrameBatch& frame, const ImageReconstruction& r);

struct FinetuneResult {
  int iterations = 0;
  int64_t pixels = 0;  // pixels of the loss (covered and inside the mask)
  double lr = 0;
  double loss_before = 0;  // rgb loss before the first step
  double loss_after = 0;   // after the last
};
// Adam on "texture.*" only (see the header comment). Nothing to fit (no covered pixel inside the
// mask) leaves the model as it is with pixels = 0. The other parameters' frozen flags are restored.
FinetuneResult finetune_texture(train::PonymationModel& model, const ImageReconstruction& r, const FrameBatch& frame,
                                int iterations, double lr);
// The loss finetune_texture minimises, with the model's current texture field.
double texture_rgb_loss(train::PonymationModel& model, const ImageReconstruction& r, const FrameBatch& frame);

// Angles [T,J,3] sampled from the model's VAE as `pony sample` does (motion_export's
// sample_angles: one decode, or chained windows past the VAE's window); throws unless the model
// has a VAE. The posed frames are pose_rigged(r.instance, angles) [T,V,3]; vertex colours
// texture_colors(model, r.base_vertices, r.feat_out).
Tensor sample_motion(const train::PonymationModel& model, int frames, uint64_t seed, int chain_steps = 100);

// The grey behind the animal in render_colored's images (0.5, the byte 128).
inline constexpr float kVideoBackground = 0.5f;
// Vertex-coloured, lit renders of posed [N,V,3] through w2c [N,4,4]: N RGB images of size^2.
std::vector<cv::Mat> render_colored(const Tensor& posed, const std::vector<int32_t>& faces, const Tensor& colors,
                                    const Tensor& light, const Tensor& w2c, const Perspective& perspective, int size);

struct AnimateOptions {
  std::filesystem::path out_dir;
  int frames = 0;  // 0: from seconds, else the VAE window
  double seconds = 0;
  double fps = 10;
  int turntable_frames = -1;  // -1: as many as frames; 0: no turntable
  int finetune = 0;
  double finetune_lr = 1e-3;  // the reference's fine-tuning rate (RunConfig has no field for it)
  uint64_t seed = 0;
  int video_size = 256;
  int chain_steps = 100;
};

struct AnimateReport {
  std::filesystem::path image;
  std::string mask_source;  // "file" or "estimated"
  std::string features_source;
  int frames = 0, turntable_frames = 0, video_size = 0;
  double fps = 0;
  uint64_t seed = 0;
  std::string video_codec;
  FinetuneResult finetune;
  std::vector<std::pair<std::string, double>> seconds;      // wall time per stage, in order, then "total"
  std::vector<std::pair<std::string, double>> cpu_seconds;  // process CPU time (all threads), the same keys
  std::vector<std::string> files;                           // relative to out_dir
};

// The whole path; `message` receives notes (estimated mask, neutral features), default stderr.
AnimateReport animate(train::PonymationModel& model, int64_t iter, const AnimateInputs& in, const AnimateOptions& o,
                      const std::function<void(const std::string&)>& message = {});
std::string report_to_json(const AnimateReport& report);

}  // namespace pony::infer
