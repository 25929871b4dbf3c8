// model_types.h: the tensors that flow between the model's parts in one step (DESIGN.md, "one
// training step"), so that each part can be written and tested on its own.
//
// Batch layout: N = B sequences x T frames, sequence-major: frame t of sequence b is n = b*T + t.
// Images are channel-last, [N,H,W,C], like core/data's Clip. Order of one forward pass:
//   encoder(FrameBatch) -> EncoderOutput
//   predict_viewpoint(pose_raw) -> Viewpoint (viewpoint.h: w2c of the selected hypothesis)
//   base shape (SDF on the tet grid -> DMTet) -> BaseMesh
//   deformation(BaseMesh, feat_key) + skeleton + articulation(tokens, feat_key, w2c) + LBS -> PosedMeshes
//   render(PosedMeshes, BaseMesh, w2c, feat_out) -> RenderOutput
//   losses(RenderOutput, FrameBatch, Viewpoint, PosedMeshes, ...) -> scalar terms
#pragma once
#include <cstdint>
#include <vector>

#include "autodiff/tape.h"

PONY_NS_BEGIN

// Targets and inputs of one step (from core/data's Clip, stacked over the B sequences).
struct FrameBatch {
  int B = 0, T = 0, H = 0, W = 0;
  Tensor rgb;    // [N,H,W,3] in [0,1]
  Tensor mask;   // [N,H,W] in [0,1]; the ground-truth mask is mask > 0.9
  Tensor dt;     // [N,H,W,2]: (dt_in, dt_out) in pixels (the losses divide by 256 as the reference)
  Tensor valid;  // [N,H,W]: 1 where the crop lay inside the video frame
  Tensor feat;   // [N,H,W,16] feature targets in [0,1]; empty when the data has none
  Tensor tokens; // [N,G,G,C] cached frozen-ViT key tokens when the encoder is "dino"; else empty
  int64_t frames() const { return int64_t(B) * T; }
};

// The image encoder's outputs (REFERENCE.md section 4).
struct EncoderOutput {
  Var tokens;    // [N,G,G,C]: the key token map Phi_t (sampled at projected bones by the articulation net)
  Var feat_key;  // [N,F]: the global feature phi_t (deformation, articulation, VAE)
  Var feat_out;  // [N,F]: conditions texture and light
  Var pose_raw;  // [N,19]: the pose head, read by predict_viewpoint
};

// The base (category) mesh from the SDF field: positions are canonical, before any deformation.
struct BaseMesh {
  Var vertices;                 // [V,3]
  std::vector<int32_t> faces;   // [F,3]
  int64_t num_vertices() const { return vertices.valid() ? vertices.shape()[0] : 0; }
};

// The instance and articulated meshes of every frame (model frame; the rigid pose is the camera's).
struct PosedMeshes {
  Var deformation;  // [N,V,3]: dV (already times 0.1, averaged over each sequence's T frames)
  Var instance;     // [N,V,3]: base + dV, the rest mesh the skeleton is estimated on
  Var angles;       // [N,20,3]: constrained bone angles in radians (empty before articulation is on)
  Var posed;        // [N,V,3]: after linear blend skinning
  Var bones;        // [N,20,2,3]: posed bone segments (start, end), for the articulation code and vis
};

// What the renderer produces for the losses (all [N,H,W,...], zero where nothing is covered).
struct RenderOutput {
  Var mask;  // [N,H,W]: soft (SoftRas) or antialiased coverage in [0,1]
  Var rgb;   // [N,H,W,3]: shaded albedo, composited over black
  Var feat;  // [N,H,W,16]: the feature field in [0,1], composited over zero
};

PONY_NS_END
