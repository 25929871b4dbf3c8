// contact_sheet.h: a PNG overview of a dataset in DATA.md's layout, to look at what a generator
// or `pony prep` produced: one row per sequence (up to max_rows, train then test), and for a few
// frames spread over the sequence the RGB crop, the mask and the first three feature channels
// (the feat16 PNG's first tile, as stored), each scaled to `tile` pixels.
#pragma once
#include <filesystem>

#include <opencv2/core.hpp>

namespace pony::data {

struct ContactSheetOptions {
  int max_rows = 6;
  int frames = 3;  // frames per row
  int tile = 128;  // side of each tile in pixels
};

// CV_8UC3 RGB; throws pony::Error naming the dataset when it holds no sequence.
cv::Mat make_contact_sheet(const std::filesystem::path& dataset, const ContactSheetOptions& options = {});

}  // namespace pony::data
