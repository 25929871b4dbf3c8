// dds.cpp: the DDS / BC1-BC3 decoder of dds.h.
#include "core/zeroad/dds.h"

#include <bit>
#include <vector>

#include "autodiff/error.h"
#include "core/zeroad/byte_reader.h"

namespace pony::data {
namespace {

constexpr uint32_t kFourCCFlag = 0x4, kRgbFlag = 0x40, kAlphaPixelsFlag = 0x1;

uint32_t fourcc(const char* s) {
  return uint32_t(uint8_t(s[0])) | (uint32_t(uint8_t(s[1])) << 8) | (uint32_t(uint8_t(s[2])) << 16) |
         (uint32_t(uint8_t(s[3])) << 24);
}

void expand565(uint16_t c, int rgb[3]) {
  const int r = (c >> 11) & 31, g = (c >> 5) & 63, b = c & 31;
  rgb[0] = (r << 3) | (r >> 2);
  rgb[1] = (g << 2) | (g >> 4);
  rgb[2] = (b << 3) | (b >> 2);
}

// Colour part (8 bytes) into out_rgba; alpha 255 except BC1's transparent code.
void decode_colour(const uint8_t* block, bool allow_three_colour, uint8_t out[64]) {
  const uint16_t c0 = uint16_t(block[0] | (block[1] << 8)), c1 = uint16_t(block[2] | (block[3] << 8));
  int p[4][4];
  expand565(c0, p[0]);
  expand565(c1, p[1]);
  p[0][3] = p[1][3] = 255;
  if (c0 > c1 || !allow_three_colour) {
    for (int k = 0; k < 3; ++k) {
      p[2][k] = (2 * p[0][k] + p[1][k]) / 3;
      p[3][k] = (p[0][k] + 2 * p[1][k]) / 3;
    }
    p[2][3] = p[3][3] = 255;
  } else {
    for (int k = 0; k < 3; ++k) {
      p[2][k] = (p[0][k] + p[1][k]) / 2;
      p[3][k] = 0;
    }
    p[2][3] = 255;
    p[3][3] = 0;
  }
  const uint32_t bits = uint32_t(block[4]) | (uint32_t(block[5]) << 8) | (uint32_t(block[6]) << 16) | (uint32_t(block[7]) << 24);
  for (int i = 0; i < 16; ++i) {
    const int code = (bits >> (2 * i)) & 3;
    for (int k = 0; k < 4; ++k) out[4 * i + k] = uint8_t(p[code][k]);
  }
}

}  // namespace

void decode_bc1_block(const uint8_t block[8], uint8_t out_rgba[64]) { decode_colour(block, true, out_rgba); }

void decode_bc2_block(const uint8_t block[16], uint8_t out_rgba[64]) {
  decode_colour(block + 8, false, out_rgba);
  for (int i = 0; i < 16; ++i) {
    const int nibble = (block[i / 2] >> (4 * (i % 2))) & 15;
    out_rgba[4 * i + 3] = uint8_t(nibble * 17);
  }
}

void decode_bc3_block(const uint8_t block[16], uint8_t out_rgba[64]) {
  decode_colour(block + 8, false, out_rgba);
  const int a0 = block[0], a1 = block[1];
  int alpha[8] = {a0, a1, 0, 0, 0, 0, 0, 0};
  if (a0 > a1) {
    for (int code = 2; code < 8; ++code) alpha[code] = ((8 - code) * a0 + (code - 1) * a1) / 7;
  } else {
    for (int code = 2; code < 6; ++code) alpha[code] = ((6 - code) * a0 + (code - 1) * a1) / 5;
    alpha[6] = 0;
    alpha[7] = 255;
  }
  uint64_t bits = 0;
  for (int k = 0; k < 6; ++k) bits |= uint64_t(block[2 + k]) << (8 * k);
  for (int i = 0; i < 16; ++i) out_rgba[4 * i + 3] = uint8_t(alpha[(bits >> (3 * i)) & 7]);
}

cv::Mat parse_dds(const uint8_t* data, size_t size, const std::string& label) {
  ByteReader in(data, size, label);
  if (in.bytes(4, "magic") != "DDS ") in.fail_at(0, "bad magic (expected \"DDS \")");
  if (in.u32("header size") != 124) in.fail_at(4, "header size is not 124");
  in.u32("flags");
  const uint32_t height = in.u32("height");
  const uint32_t width = in.u32("width");
  if (width == 0 || height == 0 || width > 16384 || height > 16384)
    in.fail_at(12, "dimensions " + std::to_string(width) + "x" + std::to_string(height) + " outside 1..16384");
  in.skip(4 + 4 + 4 + 44, "pitch, depth, mip count, reserved");
  if (in.u32("pixel format size") != 32) in.fail_at(76, "pixel format size is not 32");
  const uint32_t pf_flags = in.u32("pixel format flags");
  const uint32_t four = in.u32("fourcc");
  const uint32_t bit_count = in.u32("bit count");
  uint32_t masks[4];
  for (uint32_t& m : masks) m = in.u32("channel masks");
  in.skip(20, "caps");

  // The image is allocated only once the file is known to hold its pixels: a 128-byte header
  // claiming 16384 x 16384 must not cost 1 GB.
  cv::Mat image;
  if (pf_flags & kFourCCFlag) {
    int block_bytes = 0;
    void (*decode)(const uint8_t*, uint8_t*) = nullptr;
    if (four == fourcc("DXT1")) {
      block_bytes = 8;
      decode = decode_bc1_block;
    } else if (four == fourcc("DXT3")) {
      block_bytes = 16;
      decode = decode_bc2_block;
    } else if (four == fourcc("DXT5")) {
      block_bytes = 16;
      decode = decode_bc3_block;
    } else {
      in.fail_at(84, "unsupported fourcc (expected DXT1, DXT3 or DXT5)");
    }
    const uint32_t bw = (width + 3) / 4, bh = (height + 3) / 4;
    in.need(uint64_t(bw) * bh * block_bytes, "level 0 blocks");
    image.create(int(height), int(width), CV_8UC4);
    uint8_t texels[64];
    for (uint32_t by = 0; by < bh; ++by)
      for (uint32_t bx = 0; bx < bw; ++bx) {
        decode(in.span(size_t(block_bytes), "block"), texels);
        for (int y = 0; y < 4; ++y) {
          const uint32_t row = 4 * by + y;
          if (row >= height) break;
          uint8_t* dst = image.ptr<uint8_t>(int(row));
          for (int x = 0; x < 4; ++x) {
            const uint32_t col = 4 * bx + x;
            if (col >= width) break;
            for (int k = 0; k < 4; ++k) dst[4 * col + k] = texels[4 * (4 * y + x) + k];
          }
        }
      }
    return image;
  }
  if (!(pf_flags & kRgbFlag) || (bit_count != 24 && bit_count != 32))
    in.fail_at(80, "unsupported pixel format (expected DXT1/3/5 or 24/32-bit RGB)");
  const bool has_alpha = (pf_flags & kAlphaPixelsFlag) && masks[3] != 0;
  const int bytes_per_pixel = int(bit_count / 8);
  in.need(uint64_t(width) * height * bytes_per_pixel, "level 0 pixels");
  for (int k = 0; k < 3 + int(has_alpha); ++k)
    if (masks[k] == 0) in.fail_at(88 + 4 * k, "zero channel mask");
  image.create(int(height), int(width), CV_8UC4);
  for (uint32_t y = 0; y < height; ++y) {
    uint8_t* dst = image.ptr<uint8_t>(int(y));
    for (uint32_t x = 0; x < width; ++x) {
      const uint8_t* p = in.span(size_t(bytes_per_pixel), "pixel");
      uint32_t value = 0;
      for (int k = 0; k < bytes_per_pixel; ++k) value |= uint32_t(p[k]) << (8 * k);
      for (int k = 0; k < 4; ++k) {
        if (k == 3 && !has_alpha) {
          dst[4 * x + 3] = 255;
          continue;
        }
        const uint32_t m = masks[k];
        const int shift = std::countr_zero(m);
        const uint32_t maxv = m >> shift;
        dst[4 * x + k] = uint8_t(uint64_t((value & m) >> shift) * 255u / maxv);
      }
    }
  }
  return image;
}

cv::Mat read_dds(const std::filesystem::path& path) {
  const std::vector<uint8_t> bytes = read_file_bytes(path);
  return parse_dds(bytes.data(), bytes.size(), path.string());
}

}  // namespace pony::data
