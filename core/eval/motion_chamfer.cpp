// motion_chamfer.cpp: sequence keypoint MSE and the motion chamfer distance (motion_chamfer.h).
#include "core/eval/motion_chamfer.h"

#include <algorithm>
#include <limits>

#include "autodiff/error.h"

namespace pony::eval {

double sequence_mse(const KeypointSequence& a, const KeypointSequence& b) {
  PONY_CHECK(!a.empty() && a.size() == b.size(), "sequence_mse: sequences of ", a.size(), " and ", b.size(),
             " frames, expected the same non-zero length");
  double sum = 0;
  Eigen::Index points = 0;
  for (size_t t = 0; t < a.size(); ++t) {
    PONY_CHECK(a[t].rows() > 0 && a[t].cols() == 2 && a[t].rows() == b[t].rows() && b[t].cols() == 2,
               "sequence_mse: frame ", t, " has keypoints [", a[t].rows(), ",", a[t].cols(), "] and [", b[t].rows(),
               ",", b[t].cols(), "], expected the same [K,2]");
    PONY_CHECK(a[t].allFinite() && b[t].allFinite(), "sequence_mse: frame ", t, " holds a non-finite keypoint");
    sum += (a[t] - b[t]).squaredNorm();
    points += a[t].rows();
  }
  return sum / double(points);
}

ChamferResult motion_chamfer(const std::vector<KeypointSequence>& generated,
                             const std::vector<KeypointSequence>& reference, const char* what) {
  PONY_CHECK(!generated.empty() && !reference.empty(), what, ": ", generated.size(), " generated and ",
             reference.size(), " reference sequences, expected at least one of each");
  // One distance matrix, read by rows and by columns.
  const size_t G = generated.size(), R = reference.size();
  std::vector<double> d(G * R);
  for (size_t g = 0; g < G; ++g)
    for (size_t r = 0; r < R; ++r) d[g * R + r] = sequence_mse(generated[g], reference[r]);
  ChamferResult out;
  out.generated = int(G);
  out.reference = int(R);
  for (size_t g = 0; g < G; ++g)
    out.generated_to_reference += *std::min_element(d.begin() + ptrdiff_t(g * R), d.begin() + ptrdiff_t((g + 1) * R));
  for (size_t r = 0; r < R; ++r) {
    double best = std::numeric_limits<double>::infinity();
    for (size_t g = 0; g < G; ++g) best = std::min(best, d[g * R + r]);
    out.reference_to_generated += best;
  }
  out.generated_to_reference /= double(G);
  out.reference_to_generated /= double(R);
  out.mcd = 0.5 * (out.generated_to_reference + out.reference_to_generated);
  return out;
}

}  // namespace pony::eval
