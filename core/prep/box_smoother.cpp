// box_smoother.cpp: the Gaussian box smoothing of box_smoother.h.
#include "core/prep/box_smoother.h"

#include <algorithm>
#include <cmath>

namespace pony::data {

std::vector<double> smooth_sequence(const std::vector<double>& x, int window) {
  const int n = int(x.size());
  if (window <= 1 || n <= 2) return x;
  const double sigma = window / 4.0;
  const int radius = std::max(1, int(std::ceil(2 * sigma)));
  std::vector<double> w(size_t(2 * radius + 1));
  double total = 0;
  for (int k = -radius; k <= radius; ++k) total += w[size_t(k + radius)] = std::exp(-0.5 * k * k / (sigma * sigma));
  for (double& v : w) v /= total;
  auto at = [&](int j) {
    if (j < 0) return 2 * x[0] - x[size_t(std::min(-j, n - 1))];
    if (j >= n) return 2 * x[size_t(n - 1)] - x[size_t(std::max(2 * (n - 1) - j, 0))];
    return x[size_t(j)];
  };
  std::vector<double> y(x.size());
  for (int i = 0; i < n; ++i) {
    double s = 0;
    for (int k = -radius; k <= radius; ++k) s += w[size_t(k + radius)] * at(i + k);
    y[size_t(i)] = s;
  }
  return y;
}

std::vector<SquareBox> smooth_boxes(const std::vector<SquareBox>& boxes, int window) {
  std::vector<double> cx, cy, side;
  for (const auto& b : boxes) {
    cx.push_back(b.cx);
    cy.push_back(b.cy);
    side.push_back(b.side);
  }
  cx = smooth_sequence(cx, window);
  cy = smooth_sequence(cy, window);
  side = smooth_sequence(side, window);
  std::vector<SquareBox> out(boxes.size());
  for (size_t i = 0; i < boxes.size(); ++i) out[i] = {cx[i], cy[i], std::max(1.0, side[i])};
  return out;
}

}  // namespace pony::data
