// dds.h: DirectDraw Surface textures as 0 A.D. ships them (art/textures/**/*.cached.dds):
// BC1 (DXT1), BC2 (DXT3) and BC3 (DXT5) block compression, or uncompressed 24/32-bit RGB(A) with
// bit masks. Only mip level 0 is decoded. Rows are returned in file order (row 0 = top).
//
// Block decoding (the tests compute the same by hand): 5:6:5 endpoints expand by bit replication
// (r8 = r5 << 3 | r5 >> 2, g8 = g6 << 2 | g6 >> 4); the interpolated colours are integer
// (2 c0 + c1) / 3 and (c0 + 2 c1) / 3 per channel, or (c0 + c1) / 2 and transparent black in
// BC1's three-colour mode (c0 <= c1). BC2/BC3 colour blocks always use four colours. BC3 alpha:
// a0 > a1: (( 7 - k) a0 + k a1) / 7 for codes 2..7 with k = code - 1; else ((5 - k) a0 + k a1) / 5
// for codes 2..5, code 6 = 0, code 7 = 255. Index bits run from the least significant upward,
// texel (x, y) at bit position 2 (4 y + x) (colour) or 3 (4 y + x) (alpha).
#pragma once
#include <cstdint>
#include <filesystem>
#include <string>

#include <opencv2/core.hpp>

namespace pony::data {

// 16 RGBA texels of one 4x4 block, row-major, from 8 (BC1) or 16 (BC2, BC3) bytes.
void decode_bc1_block(const uint8_t block[8], uint8_t out_rgba[64]);
void decode_bc2_block(const uint8_t block[16], uint8_t out_rgba[64]);
void decode_bc3_block(const uint8_t block[16], uint8_t out_rgba[64]);

// Level 0 as CV_8UC4 RGBA. Throws pony::Error naming `label` and the byte offset for a bad magic or
// header size, an unsupported pixel format, zero or absurd dimensions, or truncated pixel data.
cv::Mat parse_dds(const uint8_t* data, size_t size, const std::string& label);
cv::Mat read_dds(const std::filesystem::path& path);

}  // namespace pony::data
