// dataset_format.h: the on-disk dataset layout of DATA.md, shared by the writers (pony synth,
// pony prep) and the loader: the feat16 PNG codec, the feature oracle, box files, the synthetic
// ground truth (_gt.json), dataset.json, and atomic writes (temporary name, then rename).
//
// Shapes: feature maps are float [H,W,16] row-major (channel fastest); a feat16 PNG is an 8-bit
// RGB image H x 6W (tile k holds channels 3k..3k+2; channels 16 and 17 are padding).
// Images are OpenCV matrices; colour images are RGB in memory (the writers convert to BGR).
#pragma once
#include <array>
#include <filesystem>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

namespace pony::data {

constexpr int kFeatureChannels = 16;
constexpr int kNumKeypoints = 17;
// The APT-36K keypoints in DATA.md order.
extern const std::array<const char*, kNumKeypoints> kKeypointNames;
// Mask pixels above this byte value are foreground (0.9 after /255).
constexpr int kMaskForegroundByte = 229;

// feat16 codec. A value f in [-1, 1] is stored as round((f + 1) * 127); values are clamped.
// encode: features [H,W,16] -> CV_8UC3 H x 6W (RGB byte order, as the file holds it).
cv::Mat encode_feat16(const float* features, int height, int width);
// decode: CV_8UC3 H x 6W (RGB byte order) -> [H,W,16] of byte / 255, the model's targets in [0,1].
std::vector<float> decode_feat16_targets(const cv::Mat& tiles);
// The stored byte of a value f (for tests that compare against the oracle).
inline int feat16_byte(float f) {
  const float c = f < -1 ? -1 : (f > 1 ? 1 : f);
  return int(std::lround((c + 1.0f) * 127.0f));
}

// The "oracle-v1" feature of a canonical rest-pose point p (DATA.md): 16 values, unit length.
void oracle_feature(const float p[3], float out[kFeatureChannels]);

// _box.txt: frame_id crop_x0 crop_y0 crop_w crop_h full_w full_h sharpness.
struct BoxRecord {
  int64_t frame_id = 0;
  double crop_x0 = 0, crop_y0 = 0, crop_w = 0, crop_h = 0;
  double full_w = 0, full_h = 0;
  double sharpness = 0;
};
// Throws pony::Error naming the file when it is unreadable or malformed. The first token may be
// "123_xxx"; only the part before '_' counts.
BoxRecord read_box(const std::filesystem::path& path);
std::string format_box(const BoxRecord& box);

// _gt.json (synthetic data only).
struct GroundTruthBone {
  std::string name;
  int parent = -1;
  std::array<double, 16> world{};  // row-major 4x4
};
struct GroundTruth {
  std::string asset, species, clip;
  int64_t frame = 0;
  double fov_y_deg = 25;
  std::array<double, 16> w2c{};  // row-major 4x4, OpenGL axes
  int image_size = 256;
  std::vector<std::array<double, 3>> keypoints_2d;  // (u, v, visible) in crop pixels
  std::vector<std::array<double, 3>> keypoints_3d;  // world
  std::vector<GroundTruthBone> bones;
};
std::string ground_truth_to_json(const GroundTruth& gt);
GroundTruth read_ground_truth(const std::filesystem::path& path);  // throws naming file and field

// dataset.json. `extra` carries further keys (licence, attribution, assets, clips, ...).
struct DatasetInfo {
  std::string species, source, feature = "oracle-v1";
  int image_size = 256;
  double fps = 10;
  std::string extra_json = "{}";  // a JSON object merged into the file
};
std::string dataset_info_to_json(const DatasetInfo& info);

// Pixel of a camera-space point (OpenGL axes) in an S x S crop with vertical fov (DATA.md):
// u = (f x / -z + 1) S / 2, v = (1 - f y / -z) S / 2, f = 1 / tan(fov_y / 2).
std::array<double, 2> project_to_crop(const std::array<double, 3>& camera_point, double fov_y_deg, int size);

// Atomic writes: the data goes to "<name>.tmp<ext>" beside the target, then is renamed.
void write_text_atomic(const std::filesystem::path& path, const std::string& text);
// RGB (CV_8UC3, RGB order) or grey (CV_8UC1) image; PNG or JPG by extension.
void write_image_atomic(const std::filesystem::path& path, const cv::Mat& image_rgb_or_grey);
// Reads an 8-bit image as RGB (CV_8UC3) or grey (CV_8UC1); throws naming the file.
cv::Mat read_image_rgb(const std::filesystem::path& path);
cv::Mat read_image_grey(const std::filesystem::path& path);

}  // namespace pony::data
