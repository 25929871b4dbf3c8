// scene.cpp: the test video of scene.h.
#include "scene.h"

#include <random>
#include <stdexcept>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>

namespace pony::test {

namespace {

// A blotchy texture that optical flow can lock on to (plain colour would leave flow undefined
// inside the disc).
cv::Mat texture(int seed, cv::Scalar tint) {
  cv::RNG rng(seed);
  cv::Mat small(8, 8, CV_8UC3);
  rng.fill(small, cv::RNG::UNIFORM, cv::Scalar::all(0), cv::Scalar::all(255));
  cv::Mat t;
  cv::resize(small, t, cv::Size(2 * Scene::kRadius + 9, 2 * Scene::kRadius + 9), 0, 0, cv::INTER_CUBIC);
  t = t * 0.6 + tint * 0.4;
  return t;
}

std::array<int, 2> pos1(int t) { return {20 + 3 * t, 50}; }
std::array<int, 2> pos2(int t) {
  if (t <= 16) return {80 - 3 * t, 62};
  if (t <= 30) return {32, 62};
  return {32 + 3 * (t - 30), 62};
}

void paste_disc(cv::Mat& frame, const cv::Mat& tex, std::array<int, 2> c) {
  const int r = Scene::kRadius, h = tex.cols / 2;
  for (int y = -r; y <= r; ++y)
    for (int x = -r; x <= r; ++x) {
      if (x * x + y * y > r * r) continue;
      const int fx = c[0] + x, fy = c[1] + y;
      if (fx < 0 || fy < 0 || fx >= frame.cols || fy >= frame.rows) continue;
      frame.at<cv::Vec3b>(fy, fx) = tex.at<cv::Vec3b>(h + y, h + x);
    }
}

}  // namespace

Scene make_scene(const std::filesystem::path& dir) {
  Scene s;
  s.dir = dir;
  s.video = dir / "video.avi";
  s.masks = dir / "masks";
  std::filesystem::create_directories(s.masks);
  cv::Mat background(Scene::kHeight, Scene::kWidth, CV_8UC3);
  cv::RNG rng(7);
  cv::Mat small(6, 8, CV_8UC3);
  rng.fill(small, cv::RNG::UNIFORM, cv::Scalar::all(60), cv::Scalar::all(160));
  cv::resize(small, background, background.size(), 0, 0, cv::INTER_CUBIC);
  const cv::Mat tex1 = texture(1, cv::Scalar(40, 80, 200)), tex2 = texture(2, cv::Scalar(200, 120, 40));

  cv::VideoWriter writer(s.video.string(), cv::VideoWriter::fourcc('M', 'J', 'P', 'G'), Scene::kFps,
                         cv::Size(Scene::kWidth, Scene::kHeight));
  if (!writer.isOpened()) throw std::runtime_error("scene: OpenCV cannot write MJPG .avi");
  std::mt19937 gen(11);
  std::uniform_int_distribution<int> jitter(-2, 2);
  for (int t = 0; t < Scene::kFrames; ++t) {
    cv::Mat frame = background.clone();
    const auto a = pos1(t), b = pos2(t);
    paste_disc(frame, tex1, a);
    paste_disc(frame, tex2, b);  // animal 2 passes in front
    writer.write(frame);
    const int r1 = Scene::kRadius + jitter(gen), r2 = Scene::kRadius + jitter(gen);
    cv::Mat labels(Scene::kHeight, Scene::kWidth, CV_8UC1, cv::Scalar(0));
    cv::circle(labels, cv::Point(a[0], a[1]), r1, cv::Scalar(1), cv::FILLED);
    cv::circle(labels, cv::Point(b[0], b[1]), r2, cv::Scalar(2), cv::FILLED);
    char name[32];
    std::snprintf(name, sizeof name, "frame_%04d.png", t);
    cv::imwrite((s.masks / name).string(), labels);
    s.centre1.push_back({a[0] + 0.5, a[1] + 0.5});
    s.centre2.push_back({b[0] + 0.5, b[1] + 0.5});
    s.mask_radius1.push_back(r1);
    s.mask_radius2.push_back(r2);
  }
  writer.release();
  return s;
}

void write_per_instance_masks(const Scene& s, const std::filesystem::path& masks_dir) {
  std::filesystem::create_directories(masks_dir);
  for (int t = 0; t < Scene::kFrames; ++t) {
    const cv::Mat labels = cv::imread((s.masks / cv::format("frame_%04d.png", t)).string(), cv::IMREAD_UNCHANGED);
    for (int id = 1; id <= 2; ++id) {
      cv::Mat m = (labels == id);
      cv::imwrite((masks_dir / cv::format("%05d_%d.png", t + 1, id)).string(), m);  // 1-based frame numbers
    }
  }
}

}  // namespace pony::test
