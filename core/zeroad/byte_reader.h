// byte_reader.h: a bounds-checked little-endian reader over a byte buffer, shared by the 0 A.D.
// binary readers (PMD, PSA, DDS) so that every truncated or corrupt file fails the same way:
// pony::Error "<label>: truncated at offset <n> reading <what>" (label = the file name).
#pragma once
#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

namespace pony::data {

// The whole file; throws naming the file when it cannot be read.
std::vector<uint8_t> read_file_bytes(const std::filesystem::path& path);

class ByteReader {
 public:
  ByteReader(const uint8_t* data, size_t size, std::string label)
      : data_(data), size_(size), label_(std::move(label)) {}

  size_t offset() const { return offset_; }
  size_t size() const { return size_; }
  size_t remaining() const { return size_ - offset_; }
  const std::string& label() const { return label_; }

  // Each read names what it reads, for the error message.
  uint8_t u8(const std::string& what);
  uint16_t u16(const std::string& what);
  uint32_t u32(const std::string& what);
  float f32(const std::string& what);             // any bit pattern
  float finite_f32(const std::string& what);      // throws "not finite" at its offset
  std::string bytes(size_t count, const std::string& what);
  const uint8_t* span(size_t count, const std::string& what);  // pointer to count bytes, advanced
  void skip(size_t count, const std::string& what);
  // Throws "truncated" unless count more bytes are present (count may be huge: no overflow).
  void need(uint64_t count, const std::string& what) const;

  // Throws "<label>: <message> at offset <offset>".
  [[noreturn]] void fail(const std::string& message) const;
  [[noreturn]] void fail_at(size_t offset, const std::string& message) const;

 private:
  const uint8_t* data_;
  size_t size_;
  size_t offset_ = 0;
  std::string label_;
};

}  // namespace pony::data
