// test_bytes.h: a little-endian byte-stream writer for building synthetic 0 A.D. files in tests.
#pragma once
#include <cstdint>
#include <cstring>
#include <string>
#include <vector>

namespace pony::data::test {

struct Bytes {
  std::vector<uint8_t> b;
  void u8(uint8_t v) { b.push_back(v); }
  void u16(uint16_t v) { u8(uint8_t(v)), u8(uint8_t(v >> 8)); }
  void u32(uint32_t v) { u16(uint16_t(v)), u16(uint16_t(v >> 16)); }
  void f32(float v) {
    uint32_t bits;
    std::memcpy(&bits, &v, 4);
    u32(bits);
  }
  void str(const std::string& s) { b.insert(b.end(), s.begin(), s.end()); }
  void put_u32(size_t at, uint32_t v) {
    for (int k = 0; k < 4; ++k) b[at + k] = uint8_t(v >> (8 * k));
  }
  void put_f32(size_t at, float v) {
    uint32_t bits;
    std::memcpy(&bits, &v, 4);
    put_u32(at, bits);
  }
};

}  // namespace pony::data::test
