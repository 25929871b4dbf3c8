// bench_dmtet_main.cpp: stand-alone runner of the dmtet_64 / dmtet_128 benchmark bodies (not a
// test) with a stand-in of the reference SDF field built from autodiff ops: mirrored input,
// harmonic embedding (51 dims), Linear(51->256, bias), ReLU, 4 x [Linear(256->256), ReLU],
// Linear(256->1), plus the ellipsoid prior; random weights with a small output layer, so the
// surface is about the prior's ellipsoid. With "prior" as the first argument the SDF is the prior
// alone, which isolates the DMTet part. Usage: bench_dmtet [prior] [iterations] [resolution...].
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <numbers>
#include <vector>

#include "autodiff/ops.h"
#include "autodiff/thread_pool.h"
#include "render/dmtet_bench.h"
#include "render/sdf_field.h"

using namespace pony;

namespace {

struct StandInSdf {
  Tensor freq;  // [24,3]
  std::vector<Tensor> w, g;
  Tensor b0, gb0;
  StandInSdf() {
    Rng rng(7);
    freq = Tensor(Shape{24, 3});
    const double c = 0.9 * 2 * std::numbers::pi / 7;
    for (int ax = 0; ax < 3; ++ax)
      for (int k = 0; k < 8; ++k) freq[(ax * 8 + k) * 3 + ax] = real(c * double(1 << k));
    const int dims[7] = {51, 256, 256, 256, 256, 256, 1};
    for (int l = 0; l < 6; ++l) {
      const double bound = std::sqrt(6.0 / dims[l]) * (l == 5 ? 0.01 : 1.0);
      w.push_back(Tensor::uniform(Shape{dims[l + 1], dims[l]}, rng, real(-bound), real(bound)));
      g.push_back(Tensor(w.back().shape()));
    }
    b0 = Tensor::uniform(Shape{256}, rng, real(-0.1), real(0.1));
    gb0 = Tensor(b0.shape());
  }
  Var operator()(Tape& t, Var points) {
    Var q = mirror_x(points);
    Var xf = linear(q, t.constant(freq));
    Var h = concat({q, sin(xf), cos(xf)}, -1);
    h = relu(linear(h, t.param(w[0], g[0]), t.param(b0, gb0)));
    for (int l = 1; l < 5; ++l) h = relu(linear(h, t.param(w[size_t(l)], g[size_t(l)])));
    return add(linear(h, t.param(w[5], g[5])), ellipsoid_prior(q));
  }
};

}  // namespace

int main(int argc, char** argv) {
  int a = 1;
  const bool prior_only = argc > 1 && std::strcmp(argv[1], "prior") == 0;
  if (prior_only) ++a;
  const int iterations = argc > a ? std::atoi(argv[a]) : 3;
  std::vector<int> res;
  for (int i = a + 1; i < argc; ++i) res.push_back(std::atoi(argv[i]));
  if (res.empty()) res = {64, 128};
  StandInSdf sdf;
  std::printf("threads %d, SDF: %s\n", ThreadPool::global().size(), prior_only ? "ellipsoid prior only" : "MLP + prior");
  for (int r : res) {
    const SdfEvaluator eval = prior_only ? SdfEvaluator([](Tape&, Var p) { return ellipsoid_prior(mirror_x(p)); })
                                         : SdfEvaluator([&](Tape& t, Var p) { return sdf(t, p); });
    const DmtetBenchResult b = bench_dmtet(r, eval, iterations);
    std::printf("dmtet_%d: grid %lld vertices / %lld tets; mesh %lld vertices / %lld faces; total %.1f ms "
                "(sdf forward %.1f, extraction %.1f, backward %.1f), median of %d\n",
                r, (long long)b.grid_vertices, (long long)b.grid_tets, (long long)b.mesh_vertices,
                (long long)b.mesh_faces, b.ms_total, b.ms_sdf, b.ms_extract, b.ms_backward, b.iterations);
  }
  return 0;
}
