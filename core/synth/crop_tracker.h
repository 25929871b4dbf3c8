// crop_tracker.h: square crops from per-frame animal boxes, smoothed over the sequence as in the
// paper's preprocessing (a crop that jitters with the silhouette would put the camera's shake
// into the motion the model learns). Boxes and crops are in full-frame pixels.
#pragma once
#include <vector>

namespace pony::data {

struct PixelBox {
  double x0 = 0, y0 = 0, x1 = 0, y1 = 0;
};
struct SquareCrop {
  double cx = 0, cy = 0, side = 0;
  double x0() const { return cx - 0.5 * side; }
  double y0() const { return cy - 0.5 * side; }
};

struct CropOptions {
  double margin = 0.15;       // side = (1 + 2 margin) * max(box w, box h) before smoothing
  double sigma_frames = 2.5;  // Gaussian smoothing of centre and side over frames
};

// One crop per box: centre and side smoothed (edge frames replicated), then each side grown where
// needed so that its own box still fits inside with half the margin.
std::vector<SquareCrop> smooth_crops(const std::vector<PixelBox>& boxes, const CropOptions& options = {});

}  // namespace pony::data
