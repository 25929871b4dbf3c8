// contact_sheet.cpp: see contact_sheet.h. Reads the files back from disk, so the sheet shows
// exactly what a training run will load.
#include "core/synth/contact_sheet.h"

#include <algorithm>
#include <string>
#include <vector>

#include <opencv2/imgproc.hpp>

#include "autodiff/error.h"
#include "core/data/dataset_format.h"

namespace pony::data {

namespace fs = std::filesystem;

namespace {

// Frame prefixes ("<dir>/<id>") of a sequence directory, sorted.
std::vector<fs::path> frame_prefixes(const fs::path& sequence) {
  std::vector<fs::path> out;
  for (const auto& e : fs::directory_iterator(sequence)) {
    const std::string name = e.path().filename().string();
    for (const char* suffix : {"_rgb.png", "_rgb.jpg"}) {
      const std::string s = suffix;
      if (name.size() > s.size() && name.compare(name.size() - s.size(), s.size(), s) == 0)
        out.push_back(sequence / name.substr(0, name.size() - s.size()));
    }
  }
  std::sort(out.begin(), out.end());
  return out;
}

cv::Mat tile_of(const cv::Mat& image, int side) {
  cv::Mat rgb;
  if (image.channels() == 1)
    cv::cvtColor(image, rgb, cv::COLOR_GRAY2RGB);
  else
    rgb = image;
  cv::Mat out;
  cv::resize(rgb, out, cv::Size(side, side), 0, 0, cv::INTER_AREA);
  return out;
}

}  // namespace

cv::Mat make_contact_sheet(const fs::path& dataset, const ContactSheetOptions& o) {
  PONY_CHECK(o.max_rows > 0 && o.frames > 0 && o.tile > 0, "contact sheet: rows, frames and tile must be positive");
  std::vector<fs::path> sequences;
  for (const char* split : {"train", "test"}) {
    const fs::path dir = dataset / split;
    if (!fs::is_directory(dir)) continue;
    std::vector<fs::path> here;
    for (const auto& e : fs::directory_iterator(dir))
      if (e.is_directory()) here.push_back(e.path());
    std::sort(here.begin(), here.end());
    sequences.insert(sequences.end(), here.begin(), here.end());
  }
  PONY_CHECK(!sequences.empty(), "contact sheet: dataset ", dataset.string(), " has no train/ or test/ sequences");
  // Spread the rows over all sequences rather than showing the first few.
  std::vector<fs::path> rows;
  const size_t n = std::min(sequences.size(), size_t(o.max_rows));
  for (size_t i = 0; i < n; ++i) rows.push_back(sequences[i * sequences.size() / n]);

  const int columns = 3 * o.frames;
  cv::Mat sheet(int(rows.size()) * o.tile, columns * o.tile, CV_8UC3, cv::Scalar(0, 0, 0));
  for (size_t r = 0; r < rows.size(); ++r) {
    const auto frames = frame_prefixes(rows[r]);
    for (int c = 0; c < o.frames && !frames.empty(); ++c) {
      const fs::path& prefix = frames[size_t(c) * frames.size() / size_t(o.frames)];
      const std::string p = prefix.string();
      const fs::path rgb_path = fs::exists(p + "_rgb.png") ? fs::path(p + "_rgb.png") : fs::path(p + "_rgb.jpg");
      std::vector<cv::Mat> tiles = {tile_of(read_image_rgb(rgb_path), o.tile),
                                    tile_of(read_image_grey(p + "_mask.png"), o.tile)};
      if (fs::exists(p + "_feat16.png")) {
        const cv::Mat feat = read_image_rgb(p + "_feat16.png");
        tiles.push_back(tile_of(feat(cv::Rect(0, 0, feat.cols / 6, feat.rows)), o.tile));
      }
      for (size_t k = 0; k < tiles.size(); ++k)
        tiles[k].copyTo(sheet(cv::Rect((3 * c + int(k)) * o.tile, int(r) * o.tile, o.tile, o.tile)));
    }
  }
  return sheet;
}

}  // namespace pony::data
