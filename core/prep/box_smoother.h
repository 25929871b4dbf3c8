// box_smoother.h: temporal smoothing of an instance's boxes within one contiguous segment, so
// that the crops do not jitter with the mask's frame-to-frame noise (REFERENCE 1.1: "the
// bounding-box sequence is temporally smoothed with a kernel").
//
// A box is a square: centre (cx, cy) and side in full-frame pixels (continuous coordinates,
// (0,0) the top-left corner of the frame). Each of the three is smoothed with a Gaussian of
// sigma = window / 4 frames truncated at 2 sigma, so the kernel spans about `window` frames.
// At the segment's ends the sequence is extended by odd reflection (x[-i] = 2 x[0] - x[i]), which
// keeps a steady motion steady up to the last frame instead of pulling the ends inward.
#pragma once
#include <vector>

namespace pony::data {

struct SquareBox {
  double cx = 0, cy = 0, side = 0;
};

// window <= 1: unchanged. Sides stay at least 1 pixel.
std::vector<SquareBox> smooth_boxes(const std::vector<SquareBox>& boxes, int window);

// The same filter on one scalar sequence (exposed for tests).
std::vector<double> smooth_sequence(const std::vector<double>& x, int window);

}  // namespace pony::data
