// mask_reader.h: per-frame instance masks from a folder of PNGs, in one of two layouts (detected
// from the file names):
//
//  - label layout: one PNG per video frame; the i-th file in natural order (numbers inside names
//    compare as numbers, so frame_2 < frame_10) belongs to video frame i. Pixel values are instance
//    ids: 0 = background, 1..254 = instances (8-bit grey, or 16-bit grey for more ids). An 8-bit
//    mask whose largest value is 255 is a binary single-instance mask: pixels > 127 are instance 1
//    (so soft, anti-aliased edges do not become instances of their own). Ids must be stable over
//    time (as a video segmenter or tracker gives them); the same id is the same animal.
//  - per-instance layout: chosen when every PNG is named <frame>_<instance>.png with both parts
//    decimal (e.g. 000012_3.png); pixels > 127 are the instance. Frame numbers count from the
//    smallest one present (0- and 1-based both work), so the numbers must span the whole video;
//    a frame or instance without a file has no instance there.
//
// Masks come back as CV_8UC1 images of the video frame's size with 255 inside the instance, 0
// outside. Colour PNGs whose channels differ (palette or colour-coded labels) are rejected.
#pragma once
#include <filesystem>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

namespace pony::data {

enum class MaskLayout { kLabels, kPerInstance };

struct InstanceMask {
  int id = 0;    // instance id as named in the masks (1 for binary label masks)
  cv::Mat mask;  // CV_8UC1, 255 inside
};

class MaskSource {
 public:
  // Lists the folder and detects the layout. Throws pony::Error naming the folder when it is
  // missing or holds no PNG.
  explicit MaskSource(const std::filesystem::path& dir);
  MaskLayout layout() const { return layout_; }
  const char* layout_name() const { return layout_ == MaskLayout::kLabels ? "label" : "per-instance"; }
  // Number of video frames the masks describe.
  int64_t frame_count() const { return frame_count_; }
  // The instances of frame `frame`, sorted by id. Throws pony::Error naming the file when it cannot
  // be decoded, is not a grey 8/16-bit image, or is not `expected` in size.
  std::vector<InstanceMask> read(int64_t frame, cv::Size expected) const;
  // The file(s) of a frame, for messages.
  std::string describe(int64_t frame) const;

 private:
  std::filesystem::path dir_;
  MaskLayout layout_ = MaskLayout::kLabels;
  int64_t frame_count_ = 0;
  std::vector<std::filesystem::path> label_files_;  // label layout: one per frame
  // per-instance layout: files_by_frame_[frame] = (instance id, file)
  std::vector<std::vector<std::pair<int, std::filesystem::path>>> files_by_frame_;
};

// Natural order of file names: runs of digits compare by value, the rest byte by byte.
bool natural_less(const std::string& a, const std::string& b);

}  // namespace pony::data
