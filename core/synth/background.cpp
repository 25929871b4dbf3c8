// background.cpp: the backdrops of background.h.
//
// Noise: four octaves of periodic value noise (a random lattice per octave, smoothstep
// interpolation, wrapping lattice indices), mapping [0, 1] between two random colours with a
// little per-channel variation; deterministic from the scene seed.
#include "core/synth/background.h"

#include <algorithm>
#include <cmath>

#include <opencv2/imgproc.hpp>

#include "autodiff/error.h"
#include "core/data/dataset_format.h"

namespace pony::data {

namespace {

cv::Mat periodic_noise(int side, uint64_t seed) {
  Rng rng(seed ^ 0x6e6f697365ull);
  const int octaves = 4;
  std::vector<std::vector<float>> lattice(octaves);
  std::vector<int> cells(octaves);
  for (int o = 0; o < octaves; ++o) {
    cells[size_t(o)] = 3 << o;
    lattice[size_t(o)].resize(size_t(cells[size_t(o)] * cells[size_t(o)] * 3));
    for (auto& v : lattice[size_t(o)]) v = float(rng.uniform());
  }
  std::array<float, 3> a{}, b{};
  for (int c = 0; c < 3; ++c) {
    a[size_t(c)] = float(rng.uniform(0, 255));
    b[size_t(c)] = float(rng.uniform(0, 255));
  }
  cv::Mat out(side, side, CV_8UC3);
  for (int y = 0; y < side; ++y) {
    auto* row = out.ptr<uint8_t>(y);
    for (int x = 0; x < side; ++x) {
      float acc[3] = {0, 0, 0}, amp = 0.55f, norm = 0;
      for (int o = 0; o < octaves; ++o) {
        const int n = cells[size_t(o)];
        const float fx = float(x) * n / side, fy = float(y) * n / side;
        const int x0 = int(fx), y0 = int(fy);
        float tx = fx - x0, ty = fy - y0;
        tx = tx * tx * (3 - 2 * tx);
        ty = ty * ty * (3 - 2 * ty);
        const int x1 = (x0 + 1) % n, y1 = (y0 + 1) % n;
        const auto& L = lattice[size_t(o)];
        for (int c = 0; c < 3; ++c) {
          auto at = [&](int i, int j) { return L[size_t((j * n + i) * 3 + c)]; };
          const float top = at(x0 % n, y0 % n) * (1 - tx) + at(x1, y0 % n) * tx;
          const float bot = at(x0 % n, y1) * (1 - tx) + at(x1, y1) * tx;
          acc[c] += amp * (top * (1 - ty) + bot * ty);
        }
        norm += amp;
        amp *= 0.5f;
      }
      for (int c = 0; c < 3; ++c) {
        // Shared luminance-like term plus a weaker per-channel one keeps the palette coherent.
        const float m = 0.75f * (acc[0] / norm) + 0.25f * (acc[c] / norm);
        row[3 * x + c] = uint8_t(std::clamp(std::lround(a[size_t(c)] * (1 - m) + b[size_t(c)] * m), 0L, 255L));
      }
    }
  }
  return out;
}

cv::Mat mirrored_tile(const cv::Mat& img) {
  cv::Mat fx, fy, fxy, top, bottom, out;
  cv::flip(img, fx, 1);
  cv::flip(img, fy, 0);
  cv::flip(img, fxy, -1);
  cv::hconcat(img, fx, top);
  cv::hconcat(fy, fxy, bottom);
  cv::vconcat(top, bottom, out);
  return out;
}

}  // namespace

std::vector<std::filesystem::path> list_background_images(const std::filesystem::path& dir) {
  std::error_code ec;
  PONY_CHECK(std::filesystem::is_directory(dir, ec), "background: '", dir.string(), "' is not a directory");
  std::vector<std::filesystem::path> out;
  for (const auto& e : std::filesystem::directory_iterator(dir)) {
    if (!e.is_regular_file()) continue;
    std::string ext = e.path().extension().string();
    std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return char(std::tolower(c)); });
    if (ext == ".png" || ext == ".jpg" || ext == ".jpeg") out.push_back(e.path());
  }
  std::sort(out.begin(), out.end());
  PONY_CHECK(!out.empty(), "background: no .png/.jpg images in '", dir.string(), "'");
  return out;
}

BackgroundCanvas::BackgroundCanvas(const Scene& s, const std::vector<std::filesystem::path>& images, int size)
    : size_(size), kind_(s.background), colour_(s.background_colour) {
  PONY_CHECK(size > 0, "background: size must be > 0");
  if (kind_ == BackgroundKind::kNoise) {
    canvas_ = periodic_noise(2 * size, s.seed);
  } else if (kind_ == BackgroundKind::kImage) {
    PONY_CHECK(s.background_image >= 0 && size_t(s.background_image) < images.size(), "background: image index ",
               s.background_image, " not in [0, ", images.size(), ")");
    const cv::Mat img = read_image_rgb(images[size_t(s.background_image)]);
    // Scale so the shorter side is 1.5 crops, then mirror into a periodic tile.
    const double scale = 1.5 * size / std::max(1, std::min(img.cols, img.rows));
    cv::Mat scaled;
    cv::resize(img, scaled, cv::Size(std::max(1, int(std::lround(img.cols * scale))),
                                     std::max(1, int(std::lround(img.rows * scale)))),
               0, 0, cv::INTER_AREA);
    canvas_ = mirrored_tile(scaled);
  }
}

cv::Mat BackgroundCanvas::view(double yaw, double pitch, double focal_px) const {
  cv::Mat out(size_, size_, CV_8UC3);
  if (kind_ == BackgroundKind::kSolid) {
    out.setTo(cv::Scalar(colour_[0], colour_[1], colour_[2]));
    return out;
  }
  const int W = canvas_.cols, H = canvas_.rows;
  auto wrap = [](double v, int n) {
    double r = std::fmod(v, double(n));
    return r < 0 ? r + n : r;
  };
  // Turning right (yaw decreasing about +y) moves the backdrop left in the image.
  const double ox = wrap(-yaw * focal_px, W), oy = wrap(-pitch * focal_px, H);
  const int ix = int(std::floor(ox)), iy = int(std::floor(oy));
  const float fx = float(ox - ix), fy = float(oy - iy);
  for (int y = 0; y < size_; ++y) {
    const int y0 = (iy + y) % H, y1 = (y0 + 1) % H;
    const uint8_t* r0 = canvas_.ptr<uint8_t>(y0);
    const uint8_t* r1 = canvas_.ptr<uint8_t>(y1);
    uint8_t* o = out.ptr<uint8_t>(y);
    for (int x = 0; x < size_; ++x) {
      const int x0 = (ix + x) % W, x1 = (x0 + 1) % W;
      for (int c = 0; c < 3; ++c) {
        const float top = r0[3 * x0 + c] * (1 - fx) + r0[3 * x1 + c] * fx;
        const float bot = r1[3 * x0 + c] * (1 - fx) + r1[3 * x1 + c] * fx;
        o[3 * x + c] = uint8_t(std::lround(top * (1 - fy) + bot * fy));
      }
    }
  }
  return out;
}

}  // namespace pony::data
