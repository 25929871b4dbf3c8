// byte_reader.cpp: the bounds-checked little-endian reader of byte_reader.h.
#include "core/zeroad/byte_reader.h"

#include <cmath>
#include <cstring>
#include <fstream>

#include "autodiff/error.h"

namespace pony::data {

std::vector<uint8_t> read_file_bytes(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  PONY_CHECK(in, path.string(), ": cannot open for reading");
  in.seekg(0, std::ios::end);
  const std::streamoff size = in.tellg();
  PONY_CHECK(size >= 0, path.string(), ": cannot determine the file size");
  in.seekg(0, std::ios::beg);
  std::vector<uint8_t> bytes(static_cast<size_t>(size));
  if (size > 0) in.read(reinterpret_cast<char*>(bytes.data()), size);
  PONY_CHECK(in.good() || (size == 0), path.string(), ": read failed");
  return bytes;
}

void ByteReader::need(uint64_t count, const std::string& what) const {
  if (count > uint64_t(size_ - offset_))
    throw_error(label_, ": truncated at offset ", offset_, " reading ", what, " (", count,
                " bytes needed, ", size_ - offset_, " left)");
}

void ByteReader::fail(const std::string& message) const { fail_at(offset_, message); }

void ByteReader::fail_at(size_t offset, const std::string& message) const {
  throw_error(label_, ": ", message, " at offset ", offset);
}

uint8_t ByteReader::u8(const std::string& what) {
  need(1, what);
  return data_[offset_++];
}

uint16_t ByteReader::u16(const std::string& what) {
  need(2, what);
  const uint8_t* p = data_ + offset_;
  offset_ += 2;
  return uint16_t(p[0] | (p[1] << 8));
}

uint32_t ByteReader::u32(const std::string& what) {
  need(4, what);
  const uint8_t* p = data_ + offset_;
  offset_ += 4;
  return uint32_t(p[0]) | (uint32_t(p[1]) << 8) | (uint32_t(p[2]) << 16) | (uint32_t(p[3]) << 24);
}

float ByteReader::f32(const std::string& what) {
  const uint32_t bits = u32(what);
  float value;
  std::memcpy(&value, &bits, 4);
  return value;
}

float ByteReader::finite_f32(const std::string& what) {
  const size_t at = offset_;
  const float value = f32(what);
  if (!std::isfinite(value)) fail_at(at, what + " is not finite");
  return value;
}

std::string ByteReader::bytes(size_t count, const std::string& what) {
  const uint8_t* p = span(count, what);
  return std::string(reinterpret_cast<const char*>(p), count);
}

const uint8_t* ByteReader::span(size_t count, const std::string& what) {
  need(count, what);
  const uint8_t* p = data_ + offset_;
  offset_ += count;
  return p;
}

void ByteReader::skip(size_t count, const std::string& what) { span(count, what); }

}  // namespace pony::data
