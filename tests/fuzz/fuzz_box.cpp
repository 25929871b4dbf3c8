// fuzz_box.cpp: fuzz target for the _box.txt reader (read_box, through a scratch file). On
// success all seven numbers are finite and format_box's text reads back to the same record.
// pony::Error is the only acceptable failure. Built plain (CTest driver) or with -DPONY_LIBFUZZER;
// see fuzz_common.h.
#include <cmath>

#include "autodiff/error.h"
#include "core/data/dataset_format.h"
#include "fuzz_common.h"

using pony::fuzz::violated;

namespace {

bool same(const pony::data::BoxRecord& a, const pony::data::BoxRecord& b) {
  // format_box prints 10 significant digits.
  auto close = [](double x, double y) { return std::fabs(x - y) <= 1e-9 * std::max(1.0, std::fabs(x)); };
  return a.frame_id == b.frame_id && close(a.crop_x0, b.crop_x0) && close(a.crop_y0, b.crop_y0) &&
         close(a.crop_w, b.crop_w) && close(a.crop_h, b.crop_h) && close(a.full_w, b.full_w) &&
         close(a.full_h, b.full_h) && close(a.sharpness, b.sharpness);
}

bool fuzz_one(const uint8_t* data, size_t size) {
  const auto path = pony::fuzz::write_scratch("000001_box.txt", data, size);
  try {
    const pony::data::BoxRecord box = pony::data::read_box(path);
    for (double v : {box.crop_x0, box.crop_y0, box.crop_w, box.crop_h, box.full_w, box.full_h, box.sharpness})
      if (!std::isfinite(v)) violated("fuzz_box", "non-finite field accepted");
    const std::string text = pony::data::format_box(box);
    const auto again = pony::fuzz::write_scratch("000002_box.txt", reinterpret_cast<const uint8_t*>(text.data()),
                                                 text.size());
    if (!same(pony::data::read_box(again), box)) violated("fuzz_box", "format_box does not read back");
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
  using pony::fuzz::bytes_of;
  return {bytes_of("12 10.5 20.25 128 128 640 480 0.75\n"), bytes_of("000007_box 0 0 256 256 256 256 1"),
          bytes_of("3 -12.5 -7 300.125 300.125 1920 1080 123.456e-3\n\n"),
          bytes_of("9223372036854775807 1e300 -1e300 1 1 1 1 0\n")};
}

}  // namespace

int main(int argc, char** argv) {
  return pony::fuzz::fuzz_main(argc, argv,
                               {"fuzz_box", ".txt", fuzz_one, seeds, {" ", "_", "e", "e-", "nan", "inf", "0x", "+"}});
}
#endif
