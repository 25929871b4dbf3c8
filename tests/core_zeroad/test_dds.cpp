// test_dds.cpp: BC1/BC3 blocks against colours computed by hand from the rules in dds.h, and
// whole DDS files (BC3, BC1, uncompressed BGRA, sizes not a multiple of 4, mipmaps present).
#include <gtest/gtest.h>

#include <functional>

#include "autodiff/error.h"
#include "core/zeroad/dds.h"
#include "test_bytes.h"

namespace pony::data {
namespace {

using test::Bytes;

// c0 = pure red 0xF800, c1 = pure blue 0x001F; colour code of texel (x, y) = x (rows 0xE4).
// Alpha a0 = 255 > a1 = 0, alpha code of texel i = i mod 8 (bytes 88 C6 FA twice).
const uint8_t kBc3Block[16] = {255, 0, 0x88, 0xC6, 0xFA, 0x88, 0xC6, 0xFA, 0x00, 0xF8, 0x1F, 0x00, 0xE4, 0xE4, 0xE4, 0xE4};
// By hand: c0, c1, c2 = ((2*255+0)/3, 0, (2*0+255)/3), c3 = ((255+2*0)/3, 0, (0+2*255)/3).
const int kBc3Rgb[4][3] = {{255, 0, 0}, {0, 0, 255}, {170, 0, 85}, {85, 0, 170}};
// 255, 0, then (6*255)/7 = 218, (5*255)/7 = 182, (4*255)/7 = 145, (3*255)/7 = 109, (2*255)/7 = 72, 255/7 = 36.
const int kBc3Alpha[8] = {255, 0, 218, 182, 145, 109, 72, 36};

TEST(Dds, Bc3BlockMatchesHandComputedColours) {
  uint8_t out[64];
  decode_bc3_block(kBc3Block, out);
  for (int y = 0; y < 4; ++y)
    for (int x = 0; x < 4; ++x) {
      const int i = 4 * y + x;
      for (int k = 0; k < 3; ++k) EXPECT_EQ(out[4 * i + k], kBc3Rgb[x][k]) << "texel " << x << "," << y << " channel " << k;
      EXPECT_EQ(out[4 * i + 3], kBc3Alpha[i % 8]) << "texel " << x << "," << y << " alpha";
    }
}

TEST(Dds, Bc3UsesFourColoursAndSixAlphaModeWhenEndpointsAreSwapped) {
  // c0 = blue < c1 = red must still give four opaque colours; a0 = 10 <= a1 = 110 gives the
  // 6-alpha mode: codes 2..5 = (4*10+110)/5 = 30, (3*10+2*110)/5 = 50, 70, 90; code 6 = 0, 7 = 255.
  uint8_t block[16] = {10, 110, 0x88, 0xC6, 0xFA, 0x88, 0xC6, 0xFA, 0x1F, 0x00, 0x00, 0xF8, 0xE4, 0xE4, 0xE4, 0xE4};
  const int rgb[4][3] = {{0, 0, 255}, {255, 0, 0}, {85, 0, 170}, {170, 0, 85}};
  const int alpha[8] = {10, 110, 30, 50, 70, 90, 0, 255};
  uint8_t out[64];
  decode_bc3_block(block, out);
  for (int i = 0; i < 16; ++i) {
    for (int k = 0; k < 3; ++k) EXPECT_EQ(out[4 * i + k], rgb[i % 4][k]) << "texel " << i;
    EXPECT_EQ(out[4 * i + 3], alpha[i % 8]) << "texel " << i;
  }
}

TEST(Dds, Bc1ThreeColourModeAndBitReplication) {
  // c0 = 0x8410 (r5 = 16, g6 = 32, b5 = 16 -> 132, 130, 132) > c1 = 0: four colours
  // (2*132)/3 = 88, (2*130)/3 = 86; 132/3 = 44, 130/3 = 43.
  const uint8_t four[8] = {0x10, 0x84, 0x00, 0x00, 0xE4, 0xE4, 0xE4, 0xE4};
  const int rgb4[4][4] = {{132, 130, 132, 255}, {0, 0, 0, 255}, {88, 86, 88, 255}, {44, 43, 44, 255}};
  // c0 = blue < c1 = red: three colours plus transparent black; (0+255)/2 = 127.
  const uint8_t three[8] = {0x1F, 0x00, 0x00, 0xF8, 0xE4, 0xE4, 0xE4, 0xE4};
  const int rgb3[4][4] = {{0, 0, 255, 255}, {255, 0, 0, 255}, {127, 0, 127, 255}, {0, 0, 0, 0}};
  uint8_t out[64];
  decode_bc1_block(four, out);
  for (int i = 0; i < 16; ++i)
    for (int k = 0; k < 4; ++k) EXPECT_EQ(out[4 * i + k], rgb4[i % 4][k]) << "four-colour texel " << i;
  decode_bc1_block(three, out);
  for (int i = 0; i < 16; ++i)
    for (int k = 0; k < 4; ++k) EXPECT_EQ(out[4 * i + k], rgb3[i % 4][k]) << "three-colour texel " << i;
}

Bytes dds_header(uint32_t width, uint32_t height, uint32_t mips, uint32_t pf_flags, const char* fourcc, uint32_t bits,
                 const uint32_t masks[4]) {
  Bytes d;
  d.str("DDS ");
  d.u32(124);
  d.u32(0x1007 | (mips > 1 ? 0x20000 : 0));
  d.u32(height);
  d.u32(width);
  d.u32(0);
  d.u32(0);
  d.u32(mips);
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
  EXPECT_EQ(d.b.size(), 128u);
  return d;
}

TEST(Dds, Bc3FileWithMipmapsDecodesLevelZero) {
  // 6x5 image: 2x2 blocks; block k's colour block is kBc3Block's with the alpha endpoints of k.
  Bytes d = dds_header(6, 5, 2, 0x4, "DXT5", 0, nullptr);
  for (int k = 0; k < 4; ++k) {
    uint8_t block[16];
    std::copy(kBc3Block, kBc3Block + 16, block);
    block[0] = uint8_t(255 - 40 * k);  // a0 > a1 = 0 still
    d.b.insert(d.b.end(), block, block + 16);
  }
  for (int i = 0; i < 16; ++i) d.u8(0xAB);  // mip level 1 (2x2 -> one block), ignored
  const cv::Mat img = parse_dds(d.b.data(), d.b.size(), "tiny.dds");
  ASSERT_EQ(img.type(), CV_8UC4);
  ASSERT_EQ(img.cols, 6);
  ASSERT_EQ(img.rows, 5);
  for (int y = 0; y < 5; ++y)
    for (int x = 0; x < 6; ++x) {
      const cv::Vec4b p = img.at<cv::Vec4b>(y, x);
      const int k = (y / 4) * 2 + (x / 4), bx = x % 4, by = y % 4;
      for (int c = 0; c < 3; ++c) EXPECT_EQ(p[c], kBc3Rgb[bx][c]) << x << "," << y;
      const int code = (4 * by + bx) % 8;
      const int a0 = 255 - 40 * k;
      const int expect = code == 0 ? a0 : code == 1 ? 0 : ((8 - code) * a0) / 7;
      EXPECT_EQ(p[3], expect) << x << "," << y;
    }
}

TEST(Dds, UncompressedBgraAndBgr) {
  const uint32_t bgra[4] = {0x00FF0000, 0x0000FF00, 0x000000FF, 0xFF000000};
  Bytes d = dds_header(2, 1, 1, 0x40 | 0x1, nullptr, 32, bgra);
  d.u8(10), d.u8(20), d.u8(30), d.u8(40);  // B G R A
  d.u8(50), d.u8(60), d.u8(70), d.u8(80);
  const cv::Mat img = parse_dds(d.b.data(), d.b.size(), "rgba.dds");
  EXPECT_EQ(img.at<cv::Vec4b>(0, 0), cv::Vec4b(30, 20, 10, 40));
  EXPECT_EQ(img.at<cv::Vec4b>(0, 1), cv::Vec4b(70, 60, 50, 80));
  Bytes e = dds_header(1, 1, 1, 0x40, nullptr, 24, bgra);
  e.u8(1), e.u8(2), e.u8(3);
  const cv::Mat rgb = parse_dds(e.b.data(), e.b.size(), "rgb.dds");
  EXPECT_EQ(rgb.at<cv::Vec4b>(0, 0), cv::Vec4b(3, 2, 1, 255));
}

void expect_dds_error(const Bytes& d, std::initializer_list<std::string> parts, const std::string& context) {
  try {
    parse_dds(d.b.data(), d.b.size(), "bad.dds");
    ADD_FAILURE() << context << ": did not throw";
  } catch (const pony::Error& e) {
    for (const std::string& p : parts) EXPECT_NE(std::string(e.what()).find(p), std::string::npos) << context << ": " << e.what();
  }
}

TEST(Dds, TruncatedAndCorruptFilesThrowNamingFileAndOffset) {
  Bytes good = dds_header(8, 8, 1, 0x4, "DXT5", 0, nullptr);
  for (int k = 0; k < 4; ++k) good.b.insert(good.b.end(), kBc3Block, kBc3Block + 16);
  ASSERT_NO_THROW(parse_dds(good.b.data(), good.b.size(), "bad.dds"));
  for (size_t n = 0; n < good.b.size(); ++n) {
    Bytes cut;
    cut.b.assign(good.b.begin(), good.b.begin() + long(n));
    expect_dds_error(cut, {"bad.dds", "offset"}, "cut at " + std::to_string(n));
  }
  Bytes d = good;
  d.b[0] = 'X';
  expect_dds_error(d, {"bad.dds", "magic", "offset 0"}, "magic");
  d = good;
  d.put_u32(4, 100);
  expect_dds_error(d, {"bad.dds", "header size", "offset 4"}, "header size");
  d = good;
  d.put_u32(16, 0);
  expect_dds_error(d, {"bad.dds", "dimensions", "offset 12"}, "zero width");
  d = good;
  d.b[84 + 3] = '2';  // "DXT2"
  expect_dds_error(d, {"bad.dds", "fourcc", "offset 84"}, "fourcc");
  d = good;
  d.put_u32(12, 4096);  // height: far more blocks than present
  expect_dds_error(d, {"bad.dds", "truncated at offset 128", "level 0 blocks"}, "blocks");
}

}  // namespace
}  // namespace pony::data
