// loss_plot.h: loss curves of a run as one PNG drawn with OpenCV: one panel per loss term
// ("total" first), log10 y axis, the raw values in light grey and their moving average in blue,
// with axis labels and tick values. Points are placed by iteration, so runs that log sparsely or
// resume still draw to scale.
#pragma once
#include <filesystem>
#include <vector>

#include <opencv2/core.hpp>

#include "core/train/run_dir.h"

namespace pony::train {

struct PlotOptions {
  int panel_width = 420, panel_height = 240;
  int columns = 3;
  int smooth = 0;  // moving-average window in records; 0 = about a twentieth of the records (at least 1)
};

// The figure as an 8-bit RGB image; a log without records gives a single "no data" panel.
cv::Mat plot_losses(const std::vector<LogRecord>& log, const PlotOptions& options = {});
// plot_losses written atomically to `path` (PNG).
void write_loss_plot(const std::vector<LogRecord>& log, const std::filesystem::path& path,
                     const PlotOptions& options = {});

}  // namespace pony::train
