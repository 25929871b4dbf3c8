// video_reader.cpp: VideoReader of video_reader.h.
#include "core/prep/video_reader.h"

#include <opencv2/core/utils/logger.hpp>
#include <opencv2/imgproc.hpp>

#include "autodiff/error.h"

namespace pony::data {

VideoReader::VideoReader(const std::filesystem::path& path) : path_(path) {
  PONY_CHECK(std::filesystem::exists(path), "video ", path.string(), " does not exist");
  PONY_CHECK(std::filesystem::is_regular_file(path), "video ", path.string(), " is not a file");
  bool ok = false;
  // OpenCV tries every backend in turn and logs each refusal; the error below says it once.
  const auto log_level = cv::utils::logging::setLogLevel(cv::utils::logging::LOG_LEVEL_SILENT);
  try {
    ok = cap_.open(path.string(), cv::CAP_ANY) && cap_.isOpened();
    // Some backends "open" anything; only a decoded frame proves that the file is a video.
    if (ok) ok = cap_.read(first_) && !first_.empty();
  } catch (const cv::Exception&) {
    ok = false;
  }
  cv::utils::logging::setLogLevel(log_level);
  PONY_CHECK(ok, "video ", path.string(), " cannot be opened or decoded (not a video OpenCV can read)");
  PONY_CHECK(first_.depth() == CV_8U && (first_.channels() == 3 || first_.channels() == 1), "video ",
             path.string(), ": frames must be 8-bit colour or grey");
  first_pending_ = true;
  size_ = first_.size();
  fps_ = cap_.get(cv::CAP_PROP_FPS);
  if (!(fps_ > 0 && fps_ < 1000)) fps_ = 30;  // unknown rate: the AnimalMotion videos' 30 fps
  hint_ = int64_t(cap_.get(cv::CAP_PROP_FRAME_COUNT));
}

bool VideoReader::read(cv::Mat& rgb) {
  cv::Mat bgr;
  if (first_pending_) {
    bgr = first_;
    first_pending_ = false;
    first_.release();
  } else {
    bool ok = false;
    try {
      ok = cap_.read(bgr) && !bgr.empty();
    } catch (const cv::Exception&) {
      ok = false;
    }
    if (!ok) return false;
  }
  PONY_CHECK(bgr.size() == size_, "video ", path_.string(), ": frame ", read_, " is ", bgr.cols, "x", bgr.rows,
             ", expected ", size_.width, "x", size_.height, " like the first frame");
  if (bgr.channels() == 1)
    cv::cvtColor(bgr, rgb, cv::COLOR_GRAY2RGB);
  else
    cv::cvtColor(bgr, rgb, cv::COLOR_BGR2RGB);
  ++read_;
  return true;
}

bool VideoReader::skip() {
  if (first_pending_) {
    first_pending_ = false;
    first_.release();
    ++read_;
    return true;
  }
  bool ok = false;
  try {
    ok = cap_.grab();
  } catch (const cv::Exception&) {
    ok = false;
  }
  if (ok) ++read_;
  return ok;
}

}  // namespace pony::data
