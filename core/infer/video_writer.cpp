// video_writer.cpp: see video_writer.h.
#include "core/infer/video_writer.h"

#include <unistd.h>

#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>
#include <stdexcept>
#include <system_error>

#include "autodiff/error.h"

namespace pony::infer {

namespace fs = std::filesystem;

VideoInfo write_mp4(const fs::path& path, const std::vector<cv::Mat>& frames, double fps,
                    const std::vector<std::string>& codecs) {
  PONY_CHECK(!frames.empty(), "write_mp4: no frames for ", path.string());
  PONY_CHECK(fps > 0, "write_mp4: fps must be positive for ", path.string(), ", got ", fps);
  const cv::Size size = frames[0].size();
  PONY_CHECK(size.width % 2 == 0 && size.height % 2 == 0 && size.width > 0, "write_mp4: ", path.string(),
             ": frames are ", size.width, "x", size.height, ", the encoders need even sizes");
  for (size_t i = 0; i < frames.size(); ++i)
    PONY_CHECK(frames[i].type() == CV_8UC3 && frames[i].size() == size, "write_mp4: ", path.string(), ": frame ", i,
               " is not an 8-bit RGB image of ", size.width, "x", size.height);
  // The temporary keeps the .mp4 extension: OpenCV picks the container from it.
  const fs::path tmp = path.parent_path() / (path.stem().string() + ".tmp" + std::to_string(::getpid()) + ".mp4");
  for (const std::string& c : codecs) {
    PONY_CHECK(c.size() == 4, "write_mp4: codec '", c, "' is not a FourCC");
    cv::VideoWriter writer(tmp.string(), cv::VideoWriter::fourcc(c[0], c[1], c[2], c[3]), fps, size, true);
    if (!writer.isOpened()) continue;
    cv::Mat bgr;
    for (const cv::Mat& f : frames) {
      cv::cvtColor(f, bgr, cv::COLOR_RGB2BGR);
      writer.write(bgr);
    }
    writer.release();
    std::error_code ec;
    if (!fs::exists(tmp, ec) || fs::file_size(tmp, ec) == 0) {
      fs::remove(tmp, ec);
      continue;
    }
    fs::rename(tmp, path, ec);
    if (ec) {
      fs::remove(tmp, ec);
      throw std::runtime_error("write_mp4: cannot rename the finished video to " + path.string());
    }
    return VideoInfo{c, int(frames.size()), size.width, size.height};
  }
  std::error_code ec;
  fs::remove(tmp, ec);
  throw std::runtime_error("write_mp4: no codec could write " + path.string() + " (OpenCV has no MP4 encoder)");
}

}  // namespace pony::infer
