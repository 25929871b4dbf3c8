// dataset_writer.h: one frame's five files in DATA.md's layout (<id>_rgb.png, _mask.png,
// _box.txt, _feat16.png, _gt.json), each written atomically (temporary name, then rename).
#pragma once
#include <filesystem>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "core/data/dataset_format.h"

namespace pony::data {

// One frame's contents as written to disk. (Not "FrameFiles": dataset_scan.h's FrameFiles, the
// paths of a frame, lives in this namespace too, and two definitions of one name broke the
// one-definition rule; the sanitizer pass caught it as a use-after-free.)
struct FrameRecord {
  cv::Mat rgb;                  // CV_8UC3 RGB, S x S
  cv::Mat mask;                 // CV_8UC1, S x S
  std::vector<float> features;  // [S,S,16]
  BoxRecord box;
  GroundTruth gt;
};

// The zero-padded frame id used in file names ("00007").
std::string frame_id(int frame);
// Writes <dir>/<id>_*.{png,txt,json}; throws pony::Error naming the file on failure.
void write_frame_files(const std::filesystem::path& dir, const std::string& id, const FrameRecord& frame);
// Variance of the Laplacian of the grey image: the box file's sharpness (higher = sharper).
double image_sharpness(const cv::Mat& rgb);

}  // namespace pony::data
