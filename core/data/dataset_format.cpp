// dataset_format.cpp: the DATA.md layout's codecs and readers (see dataset_format.h).
#include "core/data/dataset_format.h"

#include <cmath>
#include <cerrno>
#include <cstring>
#include <fstream>
#include <sstream>
#include <system_error>

#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "autodiff/error.h"
#include "core/config/json_integer.h"

namespace pony::data {

const std::array<const char*, kNumKeypoints> kKeypointNames = {
    "left_eye",       "right_eye",     "nose",           "neck",       "root_of_tail", "left_shoulder",
    "left_elbow",     "left_front_paw", "right_shoulder", "right_elbow", "right_front_paw", "left_hip",
    "left_knee",      "left_back_paw", "right_hip",      "right_knee", "right_back_paw"};

cv::Mat encode_feat16(const float* features, int height, int width) {
  cv::Mat tiles(height, 6 * width, CV_8UC3);
  for (int y = 0; y < height; ++y) {
    uint8_t* row = tiles.ptr<uint8_t>(y);
    for (int x = 0; x < width; ++x) {
      const float* f = features + (int64_t(y) * width + x) * kFeatureChannels;
      for (int c = 0; c < 18; ++c) {
        const int tile = c / 3, channel = c % 3;
        const float value = c < kFeatureChannels ? f[c] : 0.0f;
        row[(tile * width + x) * 3 + channel] = uint8_t(feat16_byte(value));
      }
    }
  }
  return tiles;
}

std::vector<float> decode_feat16_targets(const cv::Mat& tiles) {
  PONY_CHECK(tiles.type() == CV_8UC3 && tiles.cols % 6 == 0,
             "feat16 image must be 8-bit RGB with a width divisible by 6, got type ", tiles.type(), " and width ",
             tiles.cols);
  const int height = tiles.rows, width = tiles.cols / 6;
  std::vector<float> out(size_t(height) * width * kFeatureChannels);
  for (int y = 0; y < height; ++y) {
    const uint8_t* row = tiles.ptr<uint8_t>(y);
    for (int x = 0; x < width; ++x) {
      float* f = out.data() + (size_t(y) * width + x) * kFeatureChannels;
      for (int c = 0; c < kFeatureChannels; ++c) f[c] = row[((c / 3) * width + x) * 3 + c % 3] / 255.0f;
    }
  }
  return out;
}

void oracle_feature(const float p[3], float out[kFeatureChannels]) {
  // Computed in double so that every implementation of the definition agrees to the byte.
  const double q[3] = {std::fabs(double(p[0])), double(p[1]), double(p[2])};
  double g[kFeatureChannels];
  double norm2 = 0;
  for (int k = 0; k < kFeatureChannels; ++k) {
    const double h = 1.0 - (2.0 * k + 1.0) / 16.0;
    const double r = std::sqrt(1.0 - h * h);
    const double a = 2.399963229728653 * k;
    const double d[3] = {r * std::cos(a), h, r * std::sin(a)};
    const double w = 1.5 + 0.25 * (k % 4);
    g[k] = std::sin(M_PI * w * (d[0] * q[0] + d[1] * q[1] + d[2] * q[2]) + 0.7 * k);
    norm2 += g[k] * g[k];
  }
  const double inv = norm2 > 0 ? 1.0 / std::sqrt(norm2) : 0.0;
  for (int k = 0; k < kFeatureChannels; ++k) out[k] = float(g[k] * inv);
}

BoxRecord read_box(const std::filesystem::path& path) {
  std::ifstream in(path);
  PONY_CHECK(in.good(), "cannot read box file ", path.string());
  std::string first;
  PONY_CHECK(bool(in >> first), "box file ", path.string(), " is empty (expected 8 numbers)");
  BoxRecord box;
  const std::string id = first.substr(0, first.find('_'));
  try {
    size_t used = 0;
    box.frame_id = std::stoll(id, &used);
    PONY_CHECK(used == id.size(), "box file ", path.string(), ": frame_id '", first, "' is not an integer");
  } catch (const std::logic_error&) {
    throw Error("box file " + path.string() + ": frame_id '" + first + "' is not an integer");
  }
  double* fields[7] = {&box.crop_x0, &box.crop_y0, &box.crop_w, &box.crop_h, &box.full_w, &box.full_h, &box.sharpness};
  const char* names[7] = {"crop_x0", "crop_y0", "crop_w", "crop_h", "full_w", "full_h", "sharpness"};
  for (int i = 0; i < 7; ++i) {
    PONY_CHECK(bool(in >> *fields[i]) && std::isfinite(*fields[i]), "box file ", path.string(), ": field ", names[i],
               " is missing or not a finite number");
  }
  return box;
}

std::string format_box(const BoxRecord& box) {
  std::ostringstream s;
  s.precision(10);
  s << box.frame_id << ' ' << box.crop_x0 << ' ' << box.crop_y0 << ' ' << box.crop_w << ' ' << box.crop_h << ' '
    << box.full_w << ' ' << box.full_h << ' ' << box.sharpness << '\n';
  return s.str();
}

std::string ground_truth_to_json(const GroundTruth& gt) {
  nlohmann::ordered_json j;
  j["asset"] = gt.asset;
  j["species"] = gt.species;
  j["clip"] = gt.clip;
  j["frame"] = gt.frame;
  j["camera"] = {{"fov_y_deg", gt.fov_y_deg}, {"w2c", gt.w2c}, {"image_size", gt.image_size}};
  j["keypoint_names"] = kKeypointNames;
  j["keypoints_2d"] = gt.keypoints_2d;
  j["keypoints_3d"] = gt.keypoints_3d;
  auto bones = nlohmann::ordered_json::array();
  for (const auto& b : gt.bones) bones.push_back({{"name", b.name}, {"parent", b.parent}, {"world", b.world}});
  j["bones"] = bones;
  return j.dump(1) + "\n";
}

GroundTruth read_ground_truth(const std::filesystem::path& path) {
  std::ifstream in(path);
  PONY_CHECK(in.good(), "cannot read ground truth ", path.string());
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(in);
  } catch (const nlohmann::json::exception& e) {
    throw Error("ground truth " + path.string() + " is not valid JSON: " + e.what());
  }
  GroundTruth gt;
  std::string field;
  const auto where = [&](const std::string& f) { return "ground truth " + path.string() + ": field '" + f + "'"; };
  try {
    field = "asset", gt.asset = j.at("asset").get<std::string>();
    field = "species", gt.species = j.at("species").get<std::string>();
    field = "clip", gt.clip = j.at("clip").get<std::string>();
    field = "frame", gt.frame = require_json_integer<int64_t>(j.at("frame"), where("frame"));
    field = "camera.fov_y_deg", gt.fov_y_deg = j.at("camera").at("fov_y_deg").get<double>();
    field = "camera.w2c", gt.w2c = j.at("camera").at("w2c").get<std::array<double, 16>>();
    field = "camera.image_size", gt.image_size = require_json_integer<int>(j.at("camera").at("image_size"), where(field));
    field = "keypoints_2d", gt.keypoints_2d = j.at("keypoints_2d").get<std::vector<std::array<double, 3>>>();
    field = "keypoints_3d", gt.keypoints_3d = j.at("keypoints_3d").get<std::vector<std::array<double, 3>>>();
    field = "bones";
    for (const auto& b : j.at("bones")) {
      const std::string i = std::to_string(gt.bones.size());
      gt.bones.push_back({b.at("name").get<std::string>(),
                          require_json_integer<int>(b.at("parent"), where("bones[" + i + "].parent")),
                          b.at("world").get<std::array<double, 16>>()});
    }
  } catch (const nlohmann::json::exception& e) {
    throw Error("ground truth " + path.string() + ": field '" + field + "' is missing or malformed (" + e.what() + ")");
  }
  PONY_CHECK(gt.keypoints_2d.size() == kNumKeypoints && gt.keypoints_3d.size() == kNumKeypoints, "ground truth ",
             path.string(), ": expected ", kNumKeypoints, " keypoints, got ", gt.keypoints_2d.size(), " (2d) and ",
             gt.keypoints_3d.size(), " (3d)");
  return gt;
}

std::string dataset_info_to_json(const DatasetInfo& info) {
  nlohmann::ordered_json j;
  j["species"] = info.species;
  j["source"] = info.source;
  j["image_size"] = info.image_size;
  j["fps"] = info.fps;
  j["feature"] = info.feature;
  j["keypoint_names"] = kKeypointNames;
  const auto extra = nlohmann::ordered_json::parse(info.extra_json);
  PONY_CHECK(extra.is_object(), "dataset info: extra_json must be a JSON object");
  for (auto it = extra.begin(); it != extra.end(); ++it) j[it.key()] = it.value();
  return j.dump(2) + "\n";
}

std::array<double, 2> project_to_crop(const std::array<double, 3>& p, double fov_y_deg, int size) {
  const double f = 1.0 / std::tan(fov_y_deg * M_PI / 360.0);
  return {(f * p[0] / -p[2] + 1.0) * size / 2.0, (1.0 - f * p[1] / -p[2]) * size / 2.0};
}

namespace {
std::filesystem::path temporary_name(const std::filesystem::path& path) {
  // Keep the extension last so that OpenCV picks the right encoder.
  return path.parent_path() / (path.stem().string() + ".tmp" + path.extension().string());
}
void rename_into_place(const std::filesystem::path& tmp, const std::filesystem::path& path) {
  std::error_code ec;
  std::filesystem::rename(tmp, path, ec);
  if (ec) {
    std::filesystem::remove(tmp, ec);
    throw Error("cannot rename " + tmp.string() + " to " + path.string());
  }
}
}  // namespace

void write_text_atomic(const std::filesystem::path& path, const std::string& text) {
  const auto tmp = temporary_name(path);
  {
    std::ofstream out(tmp, std::ios::binary);
    PONY_CHECK(out.good(), "cannot write ", tmp.string());
    out << text;
    out.flush();
    if (!out.good()) {
      // A full disk: give the space back and leave no temporary behind, only the error.
      out.close();
      std::error_code ec;
      std::filesystem::remove(tmp, ec);
      PONY_CHECK(false, "writing ", path.string(), " failed (", std::strerror(errno), "); it was left as it was");
    }
  }
  rename_into_place(tmp, path);
}

void write_image_atomic(const std::filesystem::path& path, const cv::Mat& image) {
  PONY_CHECK(image.depth() == CV_8U && (image.channels() == 1 || image.channels() == 3), "image for ", path.string(),
             " must be 8-bit grey or RGB");
  cv::Mat bgr;
  if (image.channels() == 3) cv::cvtColor(image, bgr, cv::COLOR_RGB2BGR);
  const cv::Mat& out = image.channels() == 3 ? bgr : image;
  const auto tmp = temporary_name(path);
  bool ok = false;
  try {
    ok = cv::imwrite(tmp.string(), out);
  } catch (const cv::Exception& e) {
    ok = false;
  }
  if (!ok) {
    std::error_code ec;
    std::filesystem::remove(tmp, ec);
    throw Error("cannot write image " + path.string());
  }
  rename_into_place(tmp, path);
}

namespace {
cv::Mat read_image(const std::filesystem::path& path, int flags) {
  PONY_CHECK(std::filesystem::exists(path), "image ", path.string(), " does not exist");
  cv::Mat image;
  try {
    image = cv::imread(path.string(), flags);
  } catch (const cv::Exception& e) {
    image.release();
  }
  PONY_CHECK(!image.empty(), "image ", path.string(), " cannot be decoded (corrupt or not an image)");
  PONY_CHECK(image.depth() == CV_8U, "image ", path.string(), " is not 8-bit");
  return image;
}
}  // namespace

cv::Mat read_image_rgb(const std::filesystem::path& path) {
  cv::Mat bgr = read_image(path, cv::IMREAD_COLOR);
  cv::Mat rgb;
  cv::cvtColor(bgr, rgb, cv::COLOR_BGR2RGB);
  return rgb;
}

cv::Mat read_image_grey(const std::filesystem::path& path) { return read_image(path, cv::IMREAD_GRAYSCALE); }

}  // namespace pony::data
