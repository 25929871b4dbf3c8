// motion_chamfer.h: the motion chamfer distance (MCD, REFERENCE.md section 11) between two sets
// of 2D keypoint sequences, e.g. generated motions and the test clips' ground truth.
//
// A sequence is T frames of keypoints, each frame [K,2] (one point per row). The distance of two
// sequences of the same T and K is their keypoint MSE: the mean over frames and keypoints of the
// squared 2D distance |p - q|^2 (so in squared units of the coordinates; motion_eval.h feeds it
// pixels of a 256-pixel crop, giving px^2). MCD is the bidirectional average of nearest-sequence
// distances: 0.5 (mean over reference sequences of the nearest generated one's MSE + mean over
// generated sequences of the nearest reference one's MSE). It is 0 for a set against itself,
// symmetric, and positive when some sequence of one set is in none of the other.
#pragma once
#include <vector>

#include <Eigen/Core>

namespace pony::eval {

using KeypointSequence = std::vector<Eigen::MatrixXd>;  // T frames of [K,2]

// Throws pony::Error when the sequences differ in length or keypoint shape, are empty, or hold
// non-finite values.
double sequence_mse(const KeypointSequence& a, const KeypointSequence& b);

struct ChamferResult {
  double mcd = 0;
  double generated_to_reference = 0;  // mean over generated of the nearest reference MSE
  double reference_to_generated = 0;  // mean over reference of the nearest generated MSE
  int generated = 0, reference = 0;   // set sizes
};

// Throws pony::Error (naming `what`) when a set is empty or two sequences cannot be compared.
ChamferResult motion_chamfer(const std::vector<KeypointSequence>& generated,
                             const std::vector<KeypointSequence>& reference, const char* what = "motion_chamfer");

}  // namespace pony::eval
