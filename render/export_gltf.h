// export_gltf.h: a mesh, its skeleton and an animation as one glTF 2.0 binary (.glb) through
// tinygltf: what leaves the library for Blender, three.js, model-viewer and game engines.
//
// Layout. Node 0 holds the mesh (rest/bind pose, at the scene root) and the skin. Node 1, "root",
// carries the rigid pose (animated translation and rotation); the 20 bone nodes hang below it
// following the kinematic tree. Bone j's node has the rest transform L_j = M_parent^-1 M_j (M the
// rest frames of skinning.h; root bones hang from "root" with L_j = M_j) and the animated
// rotation rot(L_j) Rot_j(frame), so the joint matrix node_j * inverseBind_j (inverseBind_j = M_j^-1)
// equals G T_j: our LBS transform composed with the rigid pose G = [R | t]. The skin's joints
// are the 20 bones followed by "root" (weight 0 everywhere, identity inverse bind matrix).
// Each vertex keeps its 4 largest weights, renormalised (JOINTS_0 / WEIGHTS_0).
// The animation has one rotation channel per bone and the root's translation and rotation, one
// key per frame at t = frame / fps, LINEAR interpolation (glTF slerps rotations; consecutive
// quaternions are kept on the same hemisphere).
// Axes and units: our canonical frame is glTF's: +Y up, right-handed; the animal's body runs
// along z. One model unit is written as one glTF unit (metre); the reference's grid spans
// [-3.5, 3.5]. Both are stated in asset.extras. Colours (COLOR_0) are linear RGB in [0, 1].
// The file is written to a temporary name and renamed when complete.
// Shapes: vertices [V,3]; faces [F*3]; colours/normals [V,3] or empty; weights [V,20];
// angles [T,20,3] (radians, constraints already applied); root rotation [T,3,3] and translation
// [T,3], or empty (identity / zero).
#pragma once
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "autodiff/tensor.h"
#include "render/skeleton.h"

PONY_NS_BEGIN

struct GltfExport {
  std::string name = "pony";
  Tensor vertices;             // [V,3] rest (bind) pose
  std::vector<int32_t> faces;  // [F*3]
  Tensor colors;               // [V,3] or empty
  Tensor normals;              // [V,3] or empty: area-weighted normals of the rest mesh are written
  std::optional<Skeleton> skeleton;  // none: a static mesh
  Tensor weights;              // [V,20] skinning weights (the top 4 are written)
  std::vector<std::string> bone_names;  // one per bone, or empty: "bone_<j>"
  Tensor angles;               // [T,20,3] or empty: no animation
  Tensor root_rotation;        // [T,3,3] or empty
  Tensor root_translation;     // [T,3] or empty
  double fps = 10;
};

void write_glb(const std::string& path, const GltfExport& data);

PONY_NS_END
