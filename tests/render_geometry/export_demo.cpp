// export_demo.cpp: writes a demo of the export path (not a test): the analytic quadruped extracted
// by DMTet, its skeleton and weights, a walk-like motion (legs swinging, body bending, the root
// moving forward and turning), as <out>.glb, <out>.ply and <out>.obj, plus <out>_expected.json
// with our posed vertices (LBS with the top-4 weights, then the rigid pose) at a few frames, which
// blender_check.py compares with Blender's import. Usage: export_demo <out-prefix> [res] [frames] [fps].
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <nlohmann/json.hpp>
#include <numbers>
#include <string>

#include "autodiff/ops.h"
#include "render/dmtet.h"
#include "render/export_gltf.h"
#include "render/export_mesh.h"
#include "render/mesh_normals.h"
#include "render/skeleton.h"
#include "render/skeleton_shapes.h"
#include "render/skinning.h"
#include "render/tetgrid.h"

using namespace pony;

int main(int argc, char** argv) {
  if (argc < 2) {
    std::fprintf(stderr, "usage: export_demo <out-prefix> [resolution=64] [frames=24] [fps=24]\n");
    return 2;
  }
  const std::string out = argv[1];
  const int res = argc > 2 ? std::atoi(argv[2]) : 64;
  const int T = argc > 3 ? std::atoi(argv[3]) : 24;
  const double fps = argc > 4 ? std::atof(argv[4]) : 24;
  try {
    const TetGrid grid = make_tet_grid(res);
    Tape t;
    DmtetMesh m = marching_tets(t.constant(grid.vertices), t.constant(quadruped_sdf(grid.vertices)), grid.tets);
    const Tensor verts = m.vertices.value();
    const std::vector<int32_t>& faces = m.topology.faces;
    const int64_t V = verts.numel() / 3;
    const Tensor normals = mesh_vertex_normals(m.vertices, faces).value();
    Tensor colors(Shape{V, 3});
    for (int64_t i = 0; i < V; ++i) {  // brown body, darker legs
      const double y = verts[3 * i + 1];
      const double s = y < 0 ? 0.6 : 1.0;
      colors[3 * i] = real(0.55 * s), colors[3 * i + 1] = real(0.35 * s), colors[3 * i + 2] = real(0.2 * s);
    }
    const Skeleton sk = estimate_skeletons(verts)[0];
    const RestPose rest = rest_pose(std::span<const Skeleton>(&sk, 1));
    const Tensor weights = skinning_weights(verts.data(), V, sk);

    Tensor angles(Shape{T, kNumBones, 3}), rot(Shape{T, 3, 3}), tr(Shape{T, 3});
    for (int f = 0; f < T; ++f) {
      const double ph = 2 * std::numbers::pi * f / T;
      for (int q = 0; q < 4; ++q) {
        const double phase = ph + (q == 0 || q == 2 ? 0 : std::numbers::pi);
        angles[(f * kNumBones + leg_bone(q, 2)) * 3] = real(0.45 * std::sin(phase));
        angles[(f * kNumBones + leg_bone(q, 1)) * 3] = real(0.35 * std::max(0.0, std::sin(phase + 1)));
        angles[(f * kNumBones + leg_bone(q, 0)) * 3] = real(-0.25 * std::sin(phase));
      }
      for (int b = 0; b < 4; ++b) angles[(f * kNumBones + b) * 3 + 1] = real(0.08 * std::sin(ph));  // neck/head sway
      const double yaw = 0.3 * std::sin(ph);
      const real R[9] = {real(std::cos(yaw)), 0, real(std::sin(yaw)), 0, 1, 0, real(-std::sin(yaw)), 0, real(std::cos(yaw))};
      for (int i = 0; i < 9; ++i) rot[f * 9 + i] = R[i];
      tr[f * 3 + 1] = real(0.05 * std::sin(2 * ph));
      tr[f * 3 + 2] = real(1.5 * f / T);
    }
    GltfExport e;
    e.name = "quadruped";
    e.vertices = verts;
    e.faces = faces;
    e.colors = colors;
    e.normals = normals;
    e.skeleton = sk;
    e.weights = weights;
    e.angles = angles;
    e.root_rotation = rot;
    e.root_translation = tr;
    e.fps = fps;
    write_glb(out + ".glb", e);
    write_mesh_file(out + ".ply", verts, faces, colors, normals);
    write_mesh_file(out + ".obj", verts, faces, colors, normals);

    const Tensor top4 = dense_weights(top_k_weights(weights, 4), kNumBones);
    nlohmann::json j;
    j["fps"] = fps;
    j["vertices"] = V;
    j["frames"] = nlohmann::json::array();
    for (int f : {0, T / 3, T / 2, T - 1}) {
      Tape tf;
      Tensor af(Shape{1, kNumBones, 3}, std::span<const real>(angles.data() + f * kNumBones * 3, kNumBones * 3));
      Var posed = linear_blend_skinning(tf.constant(af), tf.constant(verts), top4, rest);
      Var rigid = apply_rigid_pose(posed, tf.constant(Tensor(Shape{1, 3, 3}, std::span<const real>(rot.data() + 9 * f, 9))),
                                   tf.constant(Tensor(Shape{1, 3}, std::span<const real>(tr.data() + 3 * f, 3))));
      std::vector<double> p(rigid.data(), rigid.data() + V * 3);
      j["frames"].push_back({{"frame", f}, {"positions", p}});
    }
    std::ofstream(out + "_expected.json") << j.dump();
    std::printf("wrote %s.glb/.ply/.obj: %lld vertices, %lld faces, %d frames at %.1f fps\n", out.c_str(), (long long)V,
                (long long)faces.size() / 3, T, fps);
  } catch (const Error& err) {
    std::fprintf(stderr, "export_demo: %s\n", err.what());
    return 1;
  }
  return 0;
}
