// fuzz_dds.cpp: fuzz target for the DDS texture parser (parse_dds on a buffer). On success the
// image is CV_8UC4, 1..16384 on a side, and the whole level was decoded from bytes inside the
// buffer (touching every texel lets ASan check the writes). pony::Error is the only acceptable
// failure. Built plain (CTest driver) or with -DPONY_LIBFUZZER; see fuzz_common.h.
#include "autodiff/error.h"
#include "core/zeroad/dds.h"
#include "fuzz_common.h"
#include "../core_zeroad/test_bytes.h"

using pony::fuzz::violated;

namespace {

bool fuzz_one(const uint8_t* data, size_t size) {
  try {
    const cv::Mat m = pony::data::parse_dds(data, size, "fuzz.dds");
    if (m.type() != CV_8UC4 || m.rows < 1 || m.cols < 1 || m.rows > 16384 || m.cols > 16384)
      violated("fuzz_dds", "bad image shape or type");
    // Block formats: 8 or 16 bytes per 4x4 block; RGB: 3 or 4 bytes per pixel. The level must fit.
    const uint64_t min_bytes = 128 + std::min<uint64_t>(uint64_t((m.cols + 3) / 4) * uint64_t((m.rows + 3) / 4) * 8,
                                                        uint64_t(m.cols) * uint64_t(m.rows) * 3);
    if (size < min_bytes) violated("fuzz_dds", "decoded more texels than the buffer holds");
    volatile uint8_t sink = 0;
    for (int y = 0; y < m.rows; ++y)
      for (int x = 0; x < 4 * m.cols; ++x) sink = sink ^ m.ptr<uint8_t>(y)[x];
    (void)sink;
    return true;
  } catch (const pony::Error&) {
    return false;
  }
}

}  // namespace

PONY_FUZZ_LIBFUZZER_ENTRY(fuzz_one)

#ifndef PONY_LIBFUZZER
namespace {

// A DDS header (layout as tests/core_zeroad/test_dds.cpp) and level-0 bytes.
pony::fuzz::Bytes dds(uint32_t width, uint32_t height, uint32_t pf_flags, const char* fourcc, uint32_t bits,
                      const uint32_t masks[4], size_t body_bytes) {
  pony::data::test::Bytes d;
  d.str("DDS ");
  d.u32(124);
  d.u32(0x1007);
  d.u32(height);
  d.u32(width);
  d.u32(0), d.u32(0), d.u32(1);
  for (int i = 0; i < 11; ++i) d.u32(0);
  d.u32(32);
  d.u32(pf_flags);
  if (fourcc)
    d.str(std::string(fourcc, 4));
  else
    d.u32(0);
  d.u32(bits);
  for (int k = 0; k < 4; ++k) d.u32(masks ? masks[k] : 0);
  for (int i = 0; i < 5; ++i) d.u32(0);
  for (size_t i = 0; i < body_bytes; ++i) d.u8(uint8_t(i * 37 + 11));
  return d.b;
}

std::vector<pony::fuzz::Bytes> seeds() {
  const uint32_t bgra[4] = {0x00ff0000u, 0x0000ff00u, 0x000000ffu, 0xff000000u};
  const uint32_t rgb565[4] = {0xf800u, 0x07e0u, 0x001fu, 0};
  return {dds(8, 8, 0x4, "DXT1", 0, nullptr, 4 * 8),  dds(6, 5, 0x4, "DXT5", 0, nullptr, 4 * 16),
          dds(4, 4, 0x4, "DXT3", 0, nullptr, 16),     dds(3, 2, 0x41, nullptr, 32, bgra, 3 * 2 * 4),
          dds(2, 3, 0x40, nullptr, 24, bgra, 2 * 3 * 3), dds(1, 1, 0x40, nullptr, 24, rgb565, 3)};
}

}  // namespace

int main(int argc, char** argv) {
  return pony::fuzz::fuzz_main(argc, argv,
                               {"fuzz_dds", ".dds", fuzz_one, seeds, {"DDS ", "DXT1", "DXT3", "DXT5", "|\0\0\0"}});
}
#endif
