// geometry_test_util.h: shared helpers of the render geometry tests: the analytic quadruped
// extracted by DMTet (vertices [V,3] and faces), and a small random-angle generator.
#pragma once
#include <cmath>
#include <vector>

#include "autodiff/tape.h"
#include "render/dmtet.h"
#include "render/skeleton_shapes.h"
#include "render/tetgrid.h"

namespace pony::test {

struct TestMesh {
  Tensor vertices;  // [V,3]
  std::vector<int32_t> faces;
};

inline TestMesh extract_quadruped(int resolution, const QuadrupedShape& shape = {}) {
  const TetGrid g = make_tet_grid(resolution);
  Tensor sdf = quadruped_sdf(g.vertices, shape);
  Tape t;
  DmtetMesh m = marching_tets(t.constant(g.vertices), t.constant(sdf), g.tets);
  return {m.vertices.value(), m.topology.faces};
}

}  // namespace pony::test
