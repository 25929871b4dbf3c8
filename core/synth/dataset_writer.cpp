// dataset_writer.cpp: the per-frame files of dataset_writer.h.
#include "core/synth/dataset_writer.h"

#include <cstdio>

#include <opencv2/imgproc.hpp>

#include "autodiff/error.h"

namespace pony::data {

std::string frame_id(int frame) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%05d", frame);
  return buf;
}

double image_sharpness(const cv::Mat& rgb) {
  cv::Mat grey, lap;
  cv::cvtColor(rgb, grey, cv::COLOR_RGB2GRAY);
  cv::Laplacian(grey, lap, CV_32F);
  cv::Scalar mean, stddev;
  cv::meanStdDev(lap, mean, stddev);
  return stddev[0] * stddev[0];
}

void write_frame_files(const std::filesystem::path& dir, const std::string& id, const FrameRecord& f) {
  const int S = f.rgb.rows;
  PONY_CHECK(f.rgb.type() == CV_8UC3 && f.rgb.cols == S && f.mask.type() == CV_8UC1 && f.mask.rows == S &&
                 f.mask.cols == S && f.features.size() == size_t(S) * size_t(S) * kFeatureChannels,
             "write_frame_files: frame ", id, " in ", dir.string(), " has mismatched image sizes");
  write_image_atomic(dir / (id + "_rgb.png"), f.rgb);
  write_image_atomic(dir / (id + "_mask.png"), f.mask);
  write_image_atomic(dir / (id + "_feat16.png"), encode_feat16(f.features.data(), S, S));
  write_text_atomic(dir / (id + "_box.txt"), format_box(f.box));
  write_text_atomic(dir / (id + "_gt.json"), ground_truth_to_json(f.gt));
}

}  // namespace pony::data
