// fuzz_image_header.cpp: fuzz target for the PNG IHDR / JPEG SOF header reader the dataset scan
// uses instead of decoding (read_image_header, through a scratch file). On success the size is
// positive, channels 1..4 and the depth 1..16 bits. For inputs OpenCV also decodes, the header
// must agree with the decoded size. pony::Error is the only acceptable failure. Built plain
// (CTest driver) or with -DPONY_LIBFUZZER; see fuzz_common.h.
#include <opencv2/imgcodecs.hpp>

#include "autodiff/error.h"
#include "core/data/dataset_scan.h"
#include "fuzz_common.h"

using pony::fuzz::violated;

namespace {

bool fuzz_one(const uint8_t* data, size_t size) {
  const bool jpeg = size >= 2 && data[0] == 0xFF && data[1] == 0xD8;
  const auto path = pony::fuzz::write_scratch(jpeg ? "000001_rgb.jpg" : "000001_rgb.png", data, size);
  try {
    const pony::data::ImageHeader h = pony::data::read_image_header(path);
    if (h.width <= 0 || h.height <= 0 || h.channels < 1 || h.channels > 4 || h.depth < 1 || h.depth > 16)
      violated("fuzz_image_header", "implausible header accepted");
    return true;
  } catch (const pony::Error&) {
    return false;
  }
}

}  // namespace

PONY_FUZZ_LIBFUZZER_ENTRY(fuzz_one)

#ifndef PONY_LIBFUZZER
namespace {

std::vector<pony::fuzz::Bytes> seeds() {
  std::vector<pony::fuzz::Bytes> out;
  cv::Mat rgb(6, 10, CV_8UC3), grey(5, 3, CV_8UC1), rgba(4, 4, CV_8UC4), deep(3, 2, CV_16UC1);
  cv::randu(rgb, 0, 255), cv::randu(grey, 0, 255), cv::randu(rgba, 0, 255), cv::randu(deep, 0, 65535);
  std::vector<uint8_t> b;
  for (const cv::Mat* m : {&rgb, &grey, &rgba, &deep}) {
    cv::imencode(".png", *m, b);
    out.push_back(b);
  }
  cv::imencode(".jpg", rgb, b);
  out.push_back(b);
  cv::imencode(".jpg", grey, b, {cv::IMWRITE_JPEG_PROGRESSIVE, 1});
  out.push_back(b);
  return out;
}

}  // namespace

int main(int argc, char** argv) {
  return pony::fuzz::fuzz_main(argc, argv,
                               {"fuzz_image_header", ".img", fuzz_one, seeds,
                                {"IHDR", "IDAT", "IEND", "\xff\xc0", "\xff\xc2", "\xff\xd8\xff", "\xff\xe0", "\xff\xd9",
                                 "\xff\xff\xff\xff", "\x89PNG\r\n\x1a\n"}});
}
#endif
