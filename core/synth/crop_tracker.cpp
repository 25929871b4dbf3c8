// crop_tracker.cpp: the crop smoothing of crop_tracker.h.
#include "core/synth/crop_tracker.h"

#include <algorithm>
#include <cmath>

#include "autodiff/error.h"

namespace pony::data {

namespace {

std::vector<double> gaussian_smooth(const std::vector<double>& x, double sigma) {
  const int n = int(x.size());
  if (sigma <= 0 || n < 2) return x;
  const int r = int(std::ceil(3 * sigma));
  std::vector<double> w(size_t(2 * r + 1));
  for (int k = -r; k <= r; ++k) w[size_t(k + r)] = std::exp(-0.5 * k * k / (sigma * sigma));
  std::vector<double> y(x.size());
  for (int i = 0; i < n; ++i) {
    double s = 0, ws = 0;
    for (int k = -r; k <= r; ++k) {
      const int j = std::clamp(i + k, 0, n - 1);
      s += w[size_t(k + r)] * x[size_t(j)];
      ws += w[size_t(k + r)];
    }
    y[size_t(i)] = s / ws;
  }
  return y;
}

}  // namespace

std::vector<SquareCrop> smooth_crops(const std::vector<PixelBox>& boxes, const CropOptions& o) {
  PONY_CHECK(o.margin >= 0 && o.sigma_frames >= 0, "smooth_crops: margin and sigma must be >= 0");
  const size_t n = boxes.size();
  std::vector<double> cx(n), cy(n), side(n);
  for (size_t i = 0; i < n; ++i) {
    const PixelBox& b = boxes[i];
    PONY_CHECK(std::isfinite(b.x0) && std::isfinite(b.y0) && std::isfinite(b.x1) && std::isfinite(b.y1) &&
                   b.x1 >= b.x0 && b.y1 >= b.y0,
               "smooth_crops: box ", i, " is not a finite box (", b.x0, ", ", b.y0, ", ", b.x1, ", ", b.y1, ")");
    cx[i] = 0.5 * (b.x0 + b.x1);
    cy[i] = 0.5 * (b.y0 + b.y1);
    side[i] = std::max(1.0, (1 + 2 * o.margin) * std::max(b.x1 - b.x0, b.y1 - b.y0));
  }
  cx = gaussian_smooth(cx, o.sigma_frames);
  cy = gaussian_smooth(cy, o.sigma_frames);
  side = gaussian_smooth(side, o.sigma_frames);
  std::vector<SquareCrop> out(n);
  for (size_t i = 0; i < n; ++i) {
    const PixelBox& b = boxes[i];
    const double need = 2 * std::max({cx[i] - b.x0, b.x1 - cx[i], cy[i] - b.y0, b.y1 - cy[i]}) * (1 + o.margin);
    out[i] = {cx[i], cy[i], std::max(side[i], need)};
  }
  return out;
}

}  // namespace pony::data
