// motion_export.h: turning a trained model's motions into files: a rigged rest mesh (the
// category's mean shape, or any instance mesh), posing it with bone angles by the model's own
// LBS, the angles as JSON, and `pony sample`'s whole path (VAE samples -> sample_<i>.json,
// sample_<i>.glb, samples.json).
//
// Shapes: rest vertices [V,3] (canonical model frame: x lateral, y up, z toward the head);
// faces [F*3]; colours [V,3] linear RGB in [0,1]; weights [V,20]; angles [T,20,3] radians
// (constraints already applied, XYZ Euler per bone as render/skinning.h); posed [T,V,3].
//
// The mean shape (REFERENCE.md 12, "the base mesh is extracted without jitter"): the SDF's DMTet
// mesh at the final grid resolution (schedule.grid_res), no jitter, no instance deformation
// (dV = 0: the deformation is image-conditioned, and the mean shape has no image); skeleton
// and skinning weights by core/model/posing.h's estimate_posing on that mesh with the model's
// skeleton options and legs attached (the state of any model trained past attach_legs_iter, as
// the stage-1 teacher of the stage-2 VAE is in the reference schedule). Vertex colours are the texture field
// at the vertices conditioned on a zero image feature: feat_out has no fixed mean we could
// know without data, and zero is the centre of the token head's bias-free last layer. Callers with
// an image (pony animate) pass that image's feat_out instead.
#pragma once
#include <opencv2/core.hpp>
#include <array>
#include <cstdint>
#include <filesystem>
#include <span>
#include <string>
#include <vector>

#include "core/train/ponymation_step.h"
#include "render/export_gltf.h"
#include "render/skeleton.h"

namespace pony::infer {

// A rest mesh with everything LBS needs. General: the mean shape or a reconstructed instance.
struct RiggedMesh {
  Tensor vertices;             // [V,3] rest pose
  std::vector<int32_t> faces;  // [F*3]
  Tensor colors;               // [V,3] or empty
  Skeleton skeleton;           // rest bones and kinematic tree
  Tensor weights;              // [V,20]
};

// Skeleton and weights of a rest mesh by the model's posing code (estimate_posing, B = T = 1).
RiggedMesh rig_mesh(const Tensor& vertices, std::vector<int32_t> faces, const SkeletonOptions& options);

// The texture field's albedo at canonical points [P,3], conditioned on feature [F] (one
// feat_out row) or, when `feature` is empty, on zeros: [P,3] in [0,1].
Tensor texture_colors(const train::PonymationModel& model, const Tensor& canonical, const Tensor& feature = {});

// The category's mean shape (see the header comment), coloured by texture_colors.
RiggedMesh mean_shape(const train::PonymationModel& model);

// The GltfExport of a rigged mesh, animated by angles [T,20,3] at fps (empty angles: static).
GltfExport rigged_export(const RiggedMesh& mesh, const Tensor& angles = {}, double fps = 10,
                         const std::string& name = "pony");
// mean_shape(model) as a GltfExport without animation (fill angles / fps before write_glb).
GltfExport mean_shape_export(const train::PonymationModel& model);

// Posed vertices [T,V,3] of the rest mesh under angles [T,20,3] (linear_blend_skinning, no
// gradient). Zero angles give the rest mesh.
Tensor pose_rigged(const RiggedMesh& mesh, const Tensor& angles);

// Names of the 20 bones (REFERENCE.md 6.1 order): the spine toward the head (b0 at the head end)
// and toward the tail, then each quadrant's leg foot bone first. Quadrant Q0 is x > 0, z > 0:
// front, and +x is the animal's left in a right-handed y-up frame facing +z.
const std::array<std::string, kNumBones>& bone_names();

// {"format": "ponymation-angles-v1", "fps", "frames", "bones": [{"name", "parent"}...],
//  "units": "radians", "convention", "angles": [T][J][3]}. Throws unless angles are [T,J,3] with
// J = names.size() = parents.size() and every value finite.
std::string angles_to_json(const Tensor& angles, std::span<const std::string> names, std::span<const int> parents,
                           double fps);
void write_angles_json(const std::filesystem::path& path, const Tensor& angles, std::span<const std::string> names,
                       std::span<const int> parents, double fps);

// w2c [N,4,4] of the reference's default view (REFERENCE.md section 8): the object turned by
// Ry(-120 deg) (its left flank and head toward the camera), 14 units in front of the camera.
Tensor default_view_w2c(int64_t n);
// The rest mesh posed by `angles` [T,20,3], rendered vertex-coloured from the default view with the
// model's light for a neutral feature, framed on the union of the frames' silhouettes (one crop
// for all frames, so motion stays visible): T images of size x size (8-bit RGB), side by side.
cv::Mat render_filmstrip(const train::PonymationModel& model, const RiggedMesh& mesh, const Tensor& angles, int size);

// `pony sample`.
struct SampleOptions {
  int count = 1;        // N sequences
  int frames = 10;      // T per sequence
  uint64_t seed = 0;
  double fps = 10;
  double scale = -1;    // latent scale; <= 0: the config's vae.sample_scale
  int window = 0;       // the VAE's window length; 0: the config's train.stage2.frames
  int overlap = 2;      // chained windows overlap by this many frames
  int chain_steps = 100;
  int strip_size = 0;   // > 0: also sample_<i>.png, the frames side by side (this many px square)
};
struct SampleRecord {
  std::string json, glb;           // file names inside the output directory
  std::string strip;               // the filmstrip PNG, when SampleOptions::strip_size > 0
  std::vector<double> join_before;  // per join of chained windows (empty when not chained)
  std::vector<double> join_after;
};
struct SampleReport {
  std::vector<SampleRecord> samples;
  int window = 0;
  bool chained = false;
};
// Throws pony::Error naming `checkpoint` unless the model has the motion VAE ("train stage 2 first").
void check_has_vae(const train::PonymationModel& model, const std::string& checkpoint);
// The angles of N sequences [N,T,20,3]: one decode of T frames when T <= window, else
// chain_samples per sequence over ceil((T - K) / (window - K)) windows, cut to T. Throws naming
// `checkpoint` when the model has no VAE ("train stage 2 first").
Tensor sample_angles(const train::PonymationModel& model, const SampleOptions& o, const std::string& checkpoint,
                     SampleReport* report = nullptr);
// Samples, writes DIR/sample_<i>.json, DIR/sample_<i>.glb (the mean shape animated), then
// DIR/samples.json listing them (each file atomically; samples.json last, so its presence means
// every sample is complete).
SampleReport write_samples(const train::PonymationModel& model, const SampleOptions& o,
                           const std::filesystem::path& out_dir, const std::string& checkpoint);

}  // namespace pony::infer
