// video_reader.h: reads a video file frame by frame through OpenCV (FFmpeg backend), as RGB.
// Frames are CV_8UC3 in RGB order, full_h x full_w; frame indices count from 0 in decode order.
// The container's frame count is only a hint (many containers get it wrong), so callers count the
// frames they actually decode.
#pragma once
#include <filesystem>

#include <opencv2/core.hpp>
#include <opencv2/videoio.hpp>

namespace pony::data {

class VideoReader {
 public:
  // Throws pony::Error naming the file when it is missing or no backend can decode it.
  explicit VideoReader(const std::filesystem::path& path);
  // The next frame (RGB) into `rgb`; false at the end of the stream. Throws when a frame decodes
  // to a size other than the first frame's.
  bool read(cv::Mat& rgb);
  // Steps over the next frame without converting it; false at the end of the stream.
  bool skip();
  double fps() const { return fps_; }
  cv::Size size() const { return size_; }
  // Frames decoded so far.
  int64_t frames_read() const { return read_; }
  // The container's own count (may be 0 or wrong).
  int64_t frame_count_hint() const { return hint_; }
  const std::filesystem::path& path() const { return path_; }

 private:
  std::filesystem::path path_;
  cv::VideoCapture cap_;
  cv::Mat first_;  // the first frame, decoded while opening to check the stream really decodes
  bool first_pending_ = false;
  double fps_ = 0;
  cv::Size size_;
  int64_t read_ = 0, hint_ = 0;
};

}  // namespace pony::data
