// safetensors.h: reading and writing the safetensors format (https://github.com/huggingface/safetensors).
//
// Layout: 8-byte little-endian header length N, N bytes of JSON
//   {"__metadata__": {str: str}, name: {"dtype": "F32", "shape": [d0, ...], "data_offsets": [b, e]}, ...}
// then the data section; offsets are relative to its start, [b, e) half-open, row-major, little-endian.
//
// The reader takes untrusted input: it validates the whole header before any tensor is touched
// (sizes, JSON, fields and their types, known dtypes, offsets inside the data section, no overlaps,
// byte counts matching shapes without overflow, unique names) and throws pony::Error naming the
// source, the tensor and the field. It never reads out of bounds and allocates only in proportion
// to the input's size. F32, F64, F16 and BF16 tensors decode into `real`; other (valid) dtypes are
// listed but reading them is an error. The writer writes F32 (or F64), pads the header with spaces
// so that the data is 8-byte aligned, and writes files atomically (temporary name, fsync, rename).
#pragma once
#include <cstdint>
#include <map>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "autodiff/scalar.h"
#include "autodiff/shape.h"
#include "autodiff/tensor.h"

PONY_NS_BEGIN

// Every dtype of the format; only the float ones can be read or written here.
enum class DType : uint8_t { BOOL, U8, I8, F8_E5M2, F8_E4M3, I16, U16, F16, BF16, I32, U32, F32, F64, I64, U64 };
const char* dtype_name(DType d);
int dtype_size(DType d);  // bytes per element
std::optional<DType> dtype_from_name(std::string_view name);

// Bit-exact conversions of one value (round trip of the storage formats).
float f16_to_float(uint16_t bits);
float bf16_to_float(uint16_t bits);

struct SafeTensorEntry {
  std::string name;
  DType dtype;
  std::vector<int64_t> shape;  // any rank; Shape (at most 6 dims) only when decoded
  uint64_t begin, end;         // byte offsets in the data section
  int64_t numel() const;
};

// A parsed file held in memory.
class SafeTensors {
 public:
  // Header lengths above this are rejected (the reference implementation's limit).
  static constexpr uint64_t kMaxHeaderBytes = 100'000'000;

  static SafeTensors load(const std::string& path);
  // `source` names the buffer in error messages.
  static SafeTensors parse(std::span<const uint8_t> bytes, std::string source = "<memory>");
  static SafeTensors parse(std::vector<uint8_t>&& bytes, std::string source = "<memory>");

  const std::string& source() const { return source_; }
  const std::map<std::string, std::string>& metadata() const { return metadata_; }
  // metadata value or error naming the key.
  const std::string& metadata(const std::string& key) const;
  // Sorted by data offset (file order).
  const std::vector<SafeTensorEntry>& entries() const { return entries_; }
  const SafeTensorEntry* find(std::string_view name) const;
  const SafeTensorEntry& entry(std::string_view name) const;  // error if absent
  bool contains(std::string_view name) const { return find(name) != nullptr; }

  // Decoded into real. tensor() needs at most 6 dims; read_into() needs out.size() == numel.
  Tensor tensor(std::string_view name) const;
  void read_into(std::string_view name, std::span<real> out) const;
  // The tensor's stored bytes.
  std::span<const uint8_t> raw(std::string_view name) const;

 private:
  SafeTensors() = default;
  void parse_header();
  std::string source_;
  std::vector<uint8_t> bytes_;  // the whole file
  uint64_t data_start_ = 0;
  std::map<std::string, std::string> metadata_;
  std::vector<SafeTensorEntry> entries_;
  std::map<std::string, size_t, std::less<>> index_;
};

// Collects tensors (as views: the data must outlive write()/to_bytes()) and metadata, then writes.
class SafeTensorsWriter {
 public:
  // dtype: F32 (default) or F64. Errors: empty, reserved or duplicate name, size mismatch.
  void add(std::string name, const Shape& shape, std::span<const real> data, DType dtype = DType::F32);
  void add(std::string name, const Tensor& t, DType dtype = DType::F32) {
    add(std::move(name), t.shape(), t.values(), dtype);
  }
  void add(std::string name, Tensor&& t, DType dtype = DType::F32) = delete;  // would dangle
  // Replaces an earlier value of the same key.
  void set_metadata(const std::string& key, std::string value);
  size_t size() const { return tensors_.size(); }

  std::vector<uint8_t> to_bytes() const;
  // Atomic: writes `path`.tmp-<pid>-<n> in the same directory, fsyncs it and renames it onto
  // `path`. On failure the temporary is removed, an existing `path` is untouched, and the error
  // names the path and the system's reason.
  void write(const std::string& path) const;

 private:
  struct Item {
    std::string name;
    Shape shape;
    std::span<const real> data;
    DType dtype;
  };
  std::string header() const;
  std::vector<Item> tensors_;
  std::vector<std::pair<std::string, std::string>> metadata_;
};

PONY_NS_END
