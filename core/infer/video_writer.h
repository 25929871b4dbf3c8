// video_writer.h: RGB frames -> an .mp4 file through OpenCV's VideoWriter, written whole or not at
// all: the frames go to a temporary name beside the target, which is renamed once the writer has
// closed it. Codecs are tried in order, H.264 ('avc1', what browsers play) first, then MPEG-4
// part 2 ('mp4v', which every FFmpeg build can encode).
// Frames: CV_8UC3 in RGB order (converted to BGR for OpenCV), all the same size; the size must be
// even in both directions (the encoders' chroma subsampling), which the writer checks.
#pragma once
#include <filesystem>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

namespace pony::infer {

struct VideoInfo {
  std::string codec;  // the FourCC that worked
  int frames = 0;
  int width = 0, height = 0;
};

// Throws pony::Error for unusable frames (none, mixed sizes, odd sizes, not 8-bit RGB) and
// std::runtime_error when no codec can write the file (an internal failure, not bad input).
VideoInfo write_mp4(const std::filesystem::path& path, const std::vector<cv::Mat>& frames_rgb, double fps,
                    const std::vector<std::string>& codecs = {"avc1", "mp4v"});

}  // namespace pony::infer
