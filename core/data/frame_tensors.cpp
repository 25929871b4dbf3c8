// frame_tensors.cpp: reading one frame into training tensors (see frame_tensors.h).
#include "core/data/frame_tensors.h"

#include <algorithm>
#include <cmath>
#include <cstring>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "autodiff/error.h"

namespace pony::data {

namespace fs = std::filesystem;

BoxRecord default_box() {
  BoxRecord b;
  b.frame_id = 0;
  b.crop_x0 = 100, b.crop_y0 = 100, b.crop_w = 512, b.crop_h = 512;
  b.full_w = 1920, b.full_h = 1080;
  b.sharpness = 0;
  return b;
}

namespace {
// The reference reads the box as float32 and truncates with .int().
int box_int(double v) { return int(float(v)); }
}  // namespace

void check_box(const BoxRecord& box, const fs::path& file) {
  const char* names[4] = {"crop_w", "crop_h", "full_w", "full_h"};
  const double values[4] = {box.crop_w, box.crop_h, box.full_w, box.full_h};
  for (int i = 0; i < 4; ++i) {
    PONY_CHECK(std::fabs(values[i]) < 1e9 && box_int(values[i]) >= 1, "box file ", file.string(), ": field ",
               names[i], " is ", values[i], ", expected at least 1");
  }
  PONY_CHECK(std::fabs(box.crop_x0) < 1e9 && std::fabs(box.crop_y0) < 1e9, "box file ", file.string(),
             ": crop_x0/crop_y0 out of range");
}

cv::Mat read_mask_channel(const fs::path& path) {
  PONY_CHECK(fs::exists(path), "mask ", path.string(), " does not exist");
  cv::Mat image;
  try {
    image = cv::imread(path.string(), cv::IMREAD_UNCHANGED);
  } catch (const cv::Exception&) {
    image.release();
  }
  PONY_CHECK(!image.empty(), "mask ", path.string(), " cannot be decoded (corrupt or not an image)");
  PONY_CHECK(image.depth() == CV_8U, "mask ", path.string(), " is not 8-bit");
  if (image.channels() == 1) return image;
  cv::Mat channel;
  // OpenCV decodes colour as BGR(A): the R channel is index 2; grey+alpha keeps grey first.
  cv::extractChannel(image, channel, image.channels() >= 3 ? 2 : 0);
  return channel;
}

cv::Mat resize_mask_nearest(const cv::Mat& mask, int size) {
  PONY_CHECK(mask.type() == CV_8UC1, "resize_mask_nearest: expected an 8-bit single-channel mask");
  if (mask.rows == size && mask.cols == size) return mask.clone();
  cv::Mat out(size, size, CV_8UC1);
  std::vector<int> xs(size), ys(size);
  const double sx = double(mask.cols) / size, sy = double(mask.rows) / size;
  for (int i = 0; i < size; ++i) {
    xs[i] = std::min(int((i + 0.5) * sx), mask.cols - 1);
    ys[i] = std::min(int((i + 0.5) * sy), mask.rows - 1);
  }
  for (int y = 0; y < size; ++y) {
    const uint8_t* src = mask.ptr<uint8_t>(ys[y]);
    uint8_t* dst = out.ptr<uint8_t>(y);
    for (int x = 0; x < size; ++x) dst[x] = src[xs[x]];
  }
  return out;
}

void distance_transforms(const cv::Mat& mask, float* out) {
  PONY_CHECK(mask.type() == CV_8UC1 && mask.rows == mask.cols, "distance_transforms: expected a square 8-bit mask");
  // The reference casts mask/255 to uint8: only byte 255 is foreground and only byte 0 background.
  const cv::Mat fg = mask == 255, bg = mask == 0;
  cv::Mat dt_in, dt_out;
  cv::distanceTransform(fg, dt_in, cv::DIST_L2, cv::DIST_MASK_PRECISE, CV_32F);
  cv::distanceTransform(bg, dt_out, cv::DIST_L2, cv::DIST_MASK_PRECISE, CV_32F);
  const int n = mask.rows;
  for (int y = 0; y < n; ++y) {
    const float* a = dt_in.ptr<float>(y);
    const float* b = dt_out.ptr<float>(y);
    float* o = out + size_t(y) * n * 2;
    for (int x = 0; x < n; ++x) o[2 * x] = a[x], o[2 * x + 1] = b[x];
  }
}

namespace {
// Python slice [start, stop) of a length-n axis (negative indices count from the end).
std::pair<int, int> python_slice(int64_t start, int64_t stop, int64_t n) {
  auto norm = [n](int64_t i) { return std::clamp<int64_t>(i < 0 ? i + n : i, 0, n); };
  const int64_t a = norm(start), b = norm(stop);
  return {int(a), int(std::max(a, b))};
}
// torch.nn.functional.interpolate(mode="nearest"): floor(dst * in / out) with a float scale.
std::vector<int> torch_nearest(int in, int out) {
  std::vector<int> idx(out);
  const float scale = float(in) / float(out);
  for (int i = 0; i < out; ++i) idx[i] = std::min(int(std::floor(float(i) * scale)), in - 1);
  return idx;
}
}  // namespace

std::vector<float> valid_mask(const BoxRecord& box, int size) {
  // get_valid_mask of the reference: ones over the frame shrunk by the margin, zero-padded by the
  // crop size plus margin, sliced at the crop, resized with "nearest". Done by index arithmetic.
  const int x0 = box_int(box.crop_x0), y0 = box_int(box.crop_y0);
  const int cw = box_int(box.crop_w), ch = box_int(box.crop_h);
  const int fw = box_int(box.full_w), fh = box_int(box.full_h);
  const int mw = int(cw * 0.02), mh = int(ch * 0.02);
  std::vector<float> out(size_t(size) * size, 0.0f);
  const int inner_w = fw - 2 * mw, inner_h = fh - 2 * mh;
  if (inner_w <= 0 || inner_h <= 0) return out;  // the reference would fail; nothing is valid
  const int64_t pad_w = inner_w + 2 * int64_t(cw + mw), pad_h = inner_h + 2 * int64_t(ch + mh);
  const auto [c0, c1] = python_slice(int64_t(x0) + cw, int64_t(x0) + 2 * int64_t(cw), pad_w);
  const auto [r0, r1] = python_slice(int64_t(y0) + ch, int64_t(y0) + 2 * int64_t(ch), pad_h);
  if (c1 <= c0 || r1 <= r0) return out;
  const std::vector<int> xs = torch_nearest(c1 - c0, size), ys = torch_nearest(r1 - r0, size);
  // In the padded frame the ones occupy [ch + mh, ch + mh + inner_h) x [cw + mw, cw + mw + inner_w).
  auto inside = [](int64_t p, int64_t lo, int64_t n) { return p >= lo && p < lo + n; };
  for (int y = 0; y < size; ++y) {
    if (!inside(r0 + ys[y], ch + mh, inner_h)) continue;
    for (int x = 0; x < size; ++x) out[size_t(y) * size + x] = inside(c0 + xs[x], cw + mw, inner_w) ? 1.0f : 0.0f;
  }
  return out;
}

std::vector<float> resize_features(const cv::Mat& tiles, int size) {
  PONY_CHECK(tiles.type() == CV_8UC3 && tiles.cols % 6 == 0 && tiles.cols == 6 * tiles.rows,
             "feat16 image must be 8-bit RGB of 6 square tiles, got ", tiles.cols, "x", tiles.rows);
  const int h = tiles.rows;
  std::vector<float> out(size_t(size) * size * kFeatureChannels);
  for (int k = 0; k < 6; ++k) {
    cv::Mat tile;
    tiles(cv::Rect(k * h, 0, h, h)).convertTo(tile, CV_32FC3, 1.0 / 255.0);
    if (h != size) {
      cv::Mat resized;
      cv::resize(tile, resized, cv::Size(size, size), 0, 0, cv::INTER_LINEAR);
      tile = resized;
    }
    for (int y = 0; y < size; ++y) {
      const float* src = tile.ptr<float>(y);
      for (int x = 0; x < size; ++x) {
        float* dst = out.data() + (size_t(y) * size + x) * kFeatureChannels;
        for (int c = 0; c < 3 && 3 * k + c < kFeatureChannels; ++c) dst[3 * k + c] = src[3 * x + c];
      }
    }
  }
  return out;
}

void flip_map(std::vector<float>& map, int size, int channels) {
  if (map.empty()) return;
  PONY_CHECK(map.size() == size_t(size) * size * channels, "flip_map: map has ", map.size(), " values, expected ",
             size_t(size) * size * channels);
  for (int y = 0; y < size; ++y) {
    float* row = map.data() + size_t(y) * size * channels;
    for (int x = 0; x < size / 2; ++x) {
      float* a = row + size_t(x) * channels;
      float* b = row + size_t(size - 1 - x) * channels;
      std::swap_ranges(a, a + channels, b);
    }
  }
}

void flip_ground_truth(GroundTruth& gt, int size) {
  for (auto& k : gt.keypoints_2d) k[0] = size - k[0];
  if (gt.keypoints_2d.size() != kNumKeypoints) return;
  // Mirrored, the animal's left side shows where its right side was.
  for (int i = 0; i < kNumKeypoints; ++i) {
    const std::string name = kKeypointNames[i];
    if (name.rfind("left_", 0) != 0) continue;
    const std::string partner = "right_" + name.substr(5);
    for (int j = 0; j < kNumKeypoints; ++j) {
      if (partner == kKeypointNames[j]) std::swap(gt.keypoints_2d[i], gt.keypoints_2d[j]);
    }
  }
}

void flip_frame(FrameTensors& f) {
  const int s = f.size;
  flip_map(f.rgb, s, 3);
  flip_map(f.mask, s, 1);
  flip_map(f.dt, s, 2);
  flip_map(f.valid, s, 1);
  flip_map(f.feat, s, kFeatureChannels);
  f.box.crop_x0 = f.box.full_w - f.box.crop_x0 - f.box.crop_w;
  if (f.gt) flip_ground_truth(*f.gt, s);
}

namespace {
FrameTensors load_frame_unguarded(const FrameFiles& files, const FrameLoadOptions& options);
}  // namespace

FrameTensors load_frame(const FrameFiles& files, const FrameLoadOptions& options) {
  try {
    return load_frame_unguarded(files, options);
  } catch (const cv::Exception& e) {
    throw Error("frame " + files.rgb.string() + ": OpenCV failed: " + e.what());
  }
}

namespace {
FrameTensors load_frame_unguarded(const FrameFiles& files, const FrameLoadOptions& options) {
  const int s = options.image_size;
  PONY_CHECK(s > 0, "load_frame: image size must be positive, got ", s);
  FrameTensors f;
  f.id = files.id;
  f.size = s;

  cv::Mat rgb = read_image_rgb(files.rgb);
  const int source_size = rgb.cols;
  if (rgb.cols != s || rgb.rows != s) {
    cv::Mat resized;
    cv::resize(rgb, resized, cv::Size(s, s), 0, 0, rgb.cols > s ? cv::INTER_AREA : cv::INTER_LINEAR);
    rgb = resized;
  }
  f.rgb.resize(size_t(s) * s * 3);
  for (int y = 0; y < s; ++y) {
    const uint8_t* src = rgb.ptr<uint8_t>(y);
    float* dst = f.rgb.data() + size_t(y) * s * 3;
    for (int i = 0; i < s * 3; ++i) dst[i] = src[i] / 255.0f;
  }

  const cv::Mat mask = resize_mask_nearest(read_mask_channel(files.mask), s);
  f.mask.resize(size_t(s) * s);
  for (int y = 0; y < s; ++y) {
    const uint8_t* src = mask.ptr<uint8_t>(y);
    for (int x = 0; x < s; ++x) f.mask[size_t(y) * s + x] = src[x] / 255.0f;
  }
  f.dt.resize(size_t(s) * s * 2);
  distance_transforms(mask, f.dt.data());

  if (files.box.empty()) {
    f.box = default_box();
  } else {
    f.box = read_box(files.box);
    check_box(f.box, files.box);
  }
  f.valid = valid_mask(f.box, s);

  if (options.features && !files.feat.empty()) {
    const cv::Mat tiles = read_image_rgb(files.feat);
    try {
      f.feat = resize_features(tiles, s);
    } catch (const Error& e) {
      throw Error("feat16 " + files.feat.string() + ": " + e.what());
    }
  }
  if (options.ground_truth && !files.gt.empty()) {
    f.gt = read_ground_truth(files.gt);
    if (source_size != s) {
      // keypoints_2d are in the crop's pixels; keep them in the resized image's pixels, and say so
      // (image_size is the grid they are stated in).
      const double scale = double(s) / source_size;
      for (auto& k : f.gt->keypoints_2d) k[0] *= scale, k[1] *= scale;
      f.gt->image_size = s;
    }
  }
  return f;
}
}  // namespace

}  // namespace pony::data
