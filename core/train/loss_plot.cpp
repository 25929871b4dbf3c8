// loss_plot.cpp: see loss_plot.h. Non-positive and non-finite values cannot sit on a log axis:
// they are left out of the panel (and of its moving average).
#include "core/train/loss_plot.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>
#include <string>

#include <opencv2/imgproc.hpp>

#include "core/data/dataset_format.h"

namespace pony::train {

namespace {

struct Series {
  std::string name;
  std::vector<double> x, y;  // iteration, log10(value)
};

const cv::Scalar kBg(255, 255, 255), kAxis(60, 60, 60), kRaw(200, 200, 200), kAvg(30, 90, 210), kText(20, 20, 20);

std::string fmt(const char* f, double v) {
  char buf[48];
  std::snprintf(buf, sizeof buf, f, v);
  return buf;
}

void text(cv::Mat& img, const std::string& s, cv::Point at, double scale = 0.38) {
  cv::putText(img, s, at, cv::FONT_HERSHEY_SIMPLEX, scale, kText, 1, cv::LINE_AA);
}

void draw_panel(cv::Mat& panel, const Series& s, int smooth) {
  panel.setTo(kBg);
  const int W = panel.cols, H = panel.rows;
  const int left = 58, right = 12, top = 22, bottom = 36;
  const cv::Rect plot(left, top, W - left - right, H - top - bottom);
  text(panel, s.name + "  (log scale)", {left, 15}, 0.45);
  cv::rectangle(panel, plot, kAxis, 1);
  text(panel, "iteration", {left + plot.width / 2 - 28, H - 6});
  if (s.x.empty()) {
    text(panel, "no positive values", {left + 10, top + plot.height / 2});
    return;
  }
  double x0 = s.x.front(), x1 = s.x.back();
  if (x1 <= x0) x1 = x0 + 1;
  double y0 = *std::min_element(s.y.begin(), s.y.end()), y1 = *std::max_element(s.y.begin(), s.y.end());
  y0 = std::floor(y0 * 2) / 2, y1 = std::ceil(y1 * 2) / 2;  // half decades
  if (y1 - y0 < 0.5) y1 = y0 + 0.5;
  auto px = [&](double x, double y) {
    return cv::Point(plot.x + int(std::lround((x - x0) / (x1 - x0) * (plot.width - 1))),
                     plot.y + plot.height - 1 - int(std::lround((y - y0) / (y1 - y0) * (plot.height - 1))));
  };
  // Ticks: the y range's ends and middle (as values, not logs), the x range's ends.
  for (double f : {0.0, 0.5, 1.0}) {
    const double y = y0 + f * (y1 - y0);
    const cv::Point p = px(x0, y);
    cv::line(panel, p, p + cv::Point(-4, 0), kAxis, 1);
    text(panel, fmt("%.2g", std::pow(10.0, y)), {4, p.y + 4}, 0.33);
  }
  text(panel, fmt("%.0f", x0), {plot.x, plot.y + plot.height + 13}, 0.33);
  const std::string xe = fmt("%.0f", x1);
  text(panel, xe, {plot.x + plot.width - 7 * int(xe.size()), plot.y + plot.height + 13}, 0.33);

  for (size_t i = 1; i < s.x.size(); ++i) cv::line(panel, px(s.x[i - 1], s.y[i - 1]), px(s.x[i], s.y[i]), kRaw, 1, cv::LINE_AA);
  const int k = smooth > 0 ? smooth : std::max(1, int(s.x.size() / 20));
  std::vector<double> avg(s.y.size());
  double run = 0;
  for (size_t i = 0; i < s.y.size(); ++i) {
    run += s.y[i];
    if (i >= size_t(k)) run -= s.y[i - size_t(k)];
    avg[i] = run / double(std::min<size_t>(i + 1, size_t(k)));
  }
  for (size_t i = 1; i < s.x.size(); ++i) cv::line(panel, px(s.x[i - 1], avg[i - 1]), px(s.x[i], avg[i]), kAvg, 2, cv::LINE_AA);
  if (s.x.size() == 1) cv::circle(panel, px(s.x[0], s.y[0]), 3, kAvg, cv::FILLED);
}

}  // namespace

cv::Mat plot_losses(const std::vector<LogRecord>& log, const PlotOptions& o) {
  std::vector<Series> series;
  std::map<std::string, size_t> index;
  for (const LogRecord& r : log) {
    if (!r.skipped.empty()) continue;
    for (const auto& [name, v] : r.losses) {
      auto it = index.find(name);
      if (it == index.end()) {
        it = index.emplace(name, series.size()).first;
        series.push_back({name, {}, {}});
      }
      if (std::isfinite(v) && v > 0) {
        series[it->second].x.push_back(double(r.iter));
        series[it->second].y.push_back(std::log10(v));
      }
    }
  }
  if (series.empty()) series.push_back({"no data", {}, {}});
  const int cols = std::max(1, std::min<int>(o.columns, int(series.size())));
  const int rows = int((series.size() + size_t(cols) - 1) / size_t(cols));
  cv::Mat img(rows * o.panel_height, cols * o.panel_width, CV_8UC3, kBg);
  for (size_t i = 0; i < series.size(); ++i) {
    cv::Mat panel = img(cv::Rect(int(i % size_t(cols)) * o.panel_width, int(i / size_t(cols)) * o.panel_height,
                                 o.panel_width, o.panel_height));
    draw_panel(panel, series[i], o.smooth);
  }
  return img;  // RGB order (write_image_atomic), so kAvg is blue
}

void write_loss_plot(const std::vector<LogRecord>& log, const std::filesystem::path& path, const PlotOptions& o) {
  data::write_image_atomic(path, plot_losses(log, o));
}

}  // namespace pony::train
