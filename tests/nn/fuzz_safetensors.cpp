// fuzz_safetensors.cpp: fuzz target for the safetensors parser (SafeTensors::parse on a buffer).
//
// Each input is parsed; on success every tensor is decoded and the parser's guarantees are
// re-checked independently (offsets inside the data section, byte counts, no overlaps, F32 round
// trip through the writer). pony::Error is the only acceptable failure; any other exception, a
// violated guarantee, or (under ASan) an out-of-bounds access is a bug.
//
// Two builds from this one file:
// - Plain (CTest): a deterministic mutation driver. `nn_fuzz_safetensors [iterations] [seed]`
//   mutates a few valid files (bit flips, byte edits, header-length corruption, truncation,
//   absurd numbers, dtype swaps, overlapping and out-of-range offsets, random headers) and runs
//   the target on each; default 20000 inputs in a few seconds. `--write-corpus DIR` writes the
//   seed files, a starting corpus for libFuzzer. A failing input is saved as
//   fuzz_safetensors_crash.bin in the working directory.
// - libFuzzer (clang, from the repository root):
//     clang++ -std=c++20 -O1 -g -fsanitize=fuzzer,address,undefined -DPONY_LIBFUZZER -I.
//       tests/nn/fuzz_safetensors.cpp nn/safetensors.cpp autodiff/tensor.cpp -o /tmp/fuzz_st
//   (one command line)
//     mkdir -p /tmp/st_corpus && <plain build>/nn_fuzz_safetensors --write-corpus /tmp/st_corpus
//     /tmp/fuzz_st -max_total_time=300 -rss_limit_mb=2048 /tmp/st_corpus
#include <algorithm>
#include <chrono>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <exception>
#include <fstream>
#include <string>
#include <vector>

#include "nn/safetensors.h"
#include "tests/fuzz/fuzz_common.h"

using pony::DType;
using pony::SafeTensorEntry;
using pony::SafeTensors;

namespace {

[[noreturn]] void violated(const char* what) {
  std::fprintf(stderr, "fuzz_safetensors: parser guarantee violated: %s\n", what);
  std::abort();
}

void check_guarantees(const SafeTensors& st, const uint8_t* data, size_t size) {
  // The data section's size, recomputed from the buffer's own header length.
  if (size < 8) violated("accepted a buffer shorter than 8 bytes");
  uint64_t n = 0;
  for (int i = 7; i >= 0; --i) n = (n << 8) | data[i];
  if (n > size - 8) violated("accepted a header longer than the buffer");
  const uint64_t data_size = size - 8 - n;
  const std::vector<SafeTensorEntry>& es = st.entries();
  uint64_t prev_end = 0;
  for (const SafeTensorEntry& e : es) {
    if (e.begin > e.end) violated("begin > end");
    uint64_t numel = 1;
    for (int64_t d : e.shape) {
      if (d < 0) violated("negative dim");
      if (__builtin_mul_overflow(numel, static_cast<uint64_t>(d), &numel)) violated("numel overflow");
    }
    uint64_t bytes = 0;
    if (__builtin_mul_overflow(numel, static_cast<uint64_t>(pony::dtype_size(e.dtype)), &bytes)) violated("bytes");
    if (bytes != e.end - e.begin) violated("byte count");
    if (e.end > data_size) violated("end beyond the data section");
    if (e.begin != e.end) {
      if (e.begin < prev_end) violated("overlap");
      prev_end = std::max(prev_end, e.end);
    }
    // raw() must lie inside the parsed buffer; touching every byte lets ASan check it.
    const std::span<const uint8_t> raw = st.raw(e.name);
    if (raw.size() != bytes) violated("raw size");
    volatile uint8_t sink = 0;
    for (uint8_t b : raw) sink = sink ^ b;
    (void)sink;
  }
}

// F32 tensors that fit a Shape go through the writer and back unchanged.
void check_round_trip(const SafeTensors& st) {
  std::vector<pony::Tensor> tensors;
  std::vector<std::string> names;
  for (const SafeTensorEntry& e : st.entries()) {
    if (e.dtype != DType::F32 || e.shape.size() > pony::Shape::kMaxDims) continue;
    if (std::any_of(e.shape.begin(), e.shape.end(), [](int64_t d) { return d > INT32_MAX; })) continue;
    tensors.push_back(st.tensor(e.name));
    names.push_back(e.name);
  }
  if (tensors.empty()) return;
  pony::SafeTensorsWriter w;
  for (size_t i = 0; i < tensors.size(); ++i) w.add(names[i], tensors[i]);
  const SafeTensors back = SafeTensors::parse(w.to_bytes(), "round trip");
  for (const std::string& name : names) {
    const auto a = st.raw(name), b = back.raw(name);
    if (a.size() != b.size() || (!a.empty() && std::memcmp(a.data(), b.data(), a.size()) != 0))
      violated("F32 round trip changed the bytes");
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  try {
    const SafeTensors st = SafeTensors::parse(std::span<const uint8_t>(data, size), "fuzz");
    check_guarantees(st, data, size);
    for (const auto& kv : st.metadata()) (void)kv;
    for (const SafeTensorEntry& e : st.entries()) {
      try {
        const pony::Tensor t = st.tensor(e.name);
        volatile pony::real sink = 0;
        for (int64_t i = 0; i < t.numel(); ++i) sink = sink + t[i];
        (void)sink;
      } catch (const pony::Error&) {
        // unsupported dtype or rank: fine
      }
    }
    check_round_trip(st);
  } catch (const pony::Error&) {
    // rejected: fine
  }
  return 0;
}

#ifndef PONY_LIBFUZZER

namespace {

// The generator and byte type every fuzz driver shares (tests/fuzz/fuzz_common.h).
using pony::fuzz::Bytes;
using pony::fuzz::Gen;

Bytes with_length(const std::string& header, const Bytes& data, uint64_t n) {
  Bytes f(8 + header.size() + data.size());
  for (int i = 0; i < 8; ++i) f[static_cast<size_t>(i)] = static_cast<uint8_t>(n >> (8 * i));
  std::copy(header.begin(), header.end(), f.begin() + 8);
  std::copy(data.begin(), data.end(), f.begin() + 8 + static_cast<long>(header.size()));
  return f;
}
Bytes file_of(const std::string& header, const Bytes& data) { return with_length(header, data, header.size()); }

uint64_t header_len(const Bytes& f) {
  uint64_t n = 0;
  for (int i = 7; i >= 0; --i) n = (n << 8) | f[static_cast<size_t>(i)];
  return n;
}
void set_header_len(Bytes& f, uint64_t n) {
  for (int i = 0; i < 8; ++i) f[static_cast<size_t>(i)] = static_cast<uint8_t>(n >> (8 * i));
}

std::vector<Bytes> seeds() {
  std::vector<Bytes> out;
  pony::Rng rng(1);
  {
    const pony::Tensor a = pony::Tensor::randn(pony::Shape{3, 4}, rng);
    const pony::Tensor b = pony::Tensor::randn(pony::Shape{5}, rng);
    const pony::Tensor s(pony::Shape{}, {pony::real(2)});
    const pony::Tensor e(pony::Shape{0, 2});
    pony::SafeTensorsWriter w;
    w.add("blocks.0.attn.qkv.weight", a);
    w.add("bias", b);
    w.add("scalar", s);
    w.add("empty", e);
    w.add("d", b, DType::F64);
    w.set_metadata("format", "pt");
    w.set_metadata("note", "x");
    out.push_back(w.to_bytes());
  }
  Bytes d16(16);
  for (size_t i = 0; i < d16.size(); ++i) d16[i] = static_cast<uint8_t>(0x3c ^ i);
  out.push_back(file_of(
      R"({"h":{"dtype":"F16","shape":[2,2],"data_offsets":[0,8]},"b":{"dtype":"BF16","shape":[4],"data_offsets":[8,16]}})",
      d16));
  out.push_back(file_of(
      R"({"__metadata__":{"a":"b"},"i":{"dtype":"I64","shape":[1],"data_offsets":[0,8]},"u":{"dtype":"U8","shape":[2,4],"data_offsets":[8,16]}})",
      d16));
  out.push_back(file_of(R"({"x":{"dtype":"F32","shape":[1,1,1,1,1,1,1],"data_offsets":[4,8]}})", d16));
  out.push_back(file_of("{}", {}));
  return out;
}

const char* const kNumbers[] = {"0", "1", "-1", "2", "7", "4294967296", "9223372036854775807", "9223372036854775808",
                                "18446744073709551615", "18446744073709551616", "1e400", "1.5", "-0",
                                "99999999999999999999999", "3"};
const char* const kDTypes[] = {"F32", "F16", "BF16", "F64", "I64", "U8", "BOOL", "F8_E4M3", "XX", "", "f32"};
const char kSpecial[] = {0, '"', '[', ']', '{', '}', ',', ':', '-', '9', '\\', ' ', '\x7f', '\xff'};

// A random header of several entries, with offsets laid out contiguously, shifted into overlaps or
// out of range, or random.
Bytes random_file(Gen& g) {
  std::string h = "{";
  uint64_t offset = 0;
  const int n = static_cast<int>(g.below(5));
  if (g.chance(30)) h += R"("__metadata__":{"k":"v","n":")" + std::to_string(g.below(1000)) + "\"},";
  for (int i = 0; i < n; ++i) {
    const char* dt = kDTypes[g.below(std::size(kDTypes))];
    const auto known = pony::dtype_from_name(dt);
    const int size = known ? pony::dtype_size(*known) : 4;
    const int ndim = static_cast<int>(g.below(8));
    uint64_t numel = 1;
    std::string shape = "[";
    for (int k = 0; k < ndim; ++k) {
      uint64_t d = g.below(4);
      if (g.chance(3)) d = uint64_t(1) << g.below(64);
      numel *= d;
      if (k) shape += ",";
      shape += std::to_string(d);
    }
    shape += "]";
    uint64_t b = offset, e = offset + numel * static_cast<uint64_t>(size);
    switch (g.below(6)) {
      case 0: b = b > 4 ? b - 4 : 0; e = b + numel * static_cast<uint64_t>(size); break;  // overlap
      case 1: e += 1 + g.below(8); break;                                                  // wrong count
      case 2: b = g.below(64); e = g.below(64); break;                                     // random
      default: break;
    }
    offset = std::max(offset, e);
    const int id = g.chance(5) ? 0 : i;  // sometimes a duplicate name
    if (i) h += ",";
    h += "\"t";
    h += std::to_string(id);
    h += "\":{\"dtype\":\"";
    h += dt;
    h += "\",\"shape\":" + shape + ",\"data_offsets\":[" + std::to_string(b) + "," + std::to_string(e) + "]}";
  }
  h += "}";
  Bytes data(std::min<uint64_t>(offset + g.below(3) * 8, 4096));
  for (auto& x : data) x = static_cast<uint8_t>(g.next());
  return file_of(h, data);
}

void mutate(Bytes& f, Gen& g) {
  switch (g.below(9)) {
    case 0: {  // bit flips
      if (f.empty()) return;
      const int k = 1 + static_cast<int>(g.below(8));
      for (int i = 0; i < k; ++i) f[g.below(f.size())] ^= static_cast<uint8_t>(1u << g.below(8));
      break;
    }
    case 1: {  // special bytes
      if (f.empty()) return;
      const int k = 1 + static_cast<int>(g.below(4));
      for (int i = 0; i < k; ++i) f[g.below(f.size())] = static_cast<uint8_t>(kSpecial[g.below(sizeof kSpecial)]);
      break;
    }
    case 2: {  // header length corruption
      if (f.size() < 8) return;
      const uint64_t n = header_len(f), s = f.size();
      const uint64_t choices[] = {0, 1, n - 1, n + 1, s - 8, s - 7, s, uint64_t(1) << 63, ~uint64_t(0),
                                  100'000'001, g.next(), n + g.below(64)};
      set_header_len(f, choices[g.below(std::size(choices))]);
      break;
    }
    case 3:  // truncation
      f.resize(g.below(f.size() + 1));
      break;
    case 4: {  // replace a number in the header, keeping the length field consistent
      if (f.size() < 8) return;
      const uint64_t n = header_len(f);
      if (n > f.size() - 8) return;
      std::vector<size_t> starts;
      for (size_t i = 8; i < 8 + n; ++i)
        if (f[i] >= '0' && f[i] <= '9' && (f[i - 1] < '0' || f[i - 1] > '9')) starts.push_back(i);
      if (starts.empty()) return;
      const size_t b = starts[g.below(starts.size())];
      size_t e = b;
      while (e < 8 + n && f[e] >= '0' && f[e] <= '9') ++e;
      const std::string rep = kNumbers[g.below(std::size(kNumbers))];
      f.erase(f.begin() + static_cast<long>(b), f.begin() + static_cast<long>(e));
      f.insert(f.begin() + static_cast<long>(b), rep.begin(), rep.end());
      set_header_len(f, n - (e - b) + rep.size());
      break;
    }
    case 5: {  // swap a dtype name
      if (f.size() < 8) return;
      const uint64_t n = header_len(f);
      if (n > f.size() - 8) return;
      const std::string text(f.begin() + 8, f.begin() + 8 + static_cast<long>(n));
      const size_t at = text.find("\"dtype\":\"");
      if (at == std::string::npos) return;
      const size_t b = at + 9, e = text.find('"', b);
      if (e == std::string::npos) return;
      const std::string rep = kDTypes[g.below(std::size(kDTypes))];
      std::string t2 = text.substr(0, b) + rep + text.substr(e);
      Bytes data(f.begin() + 8 + static_cast<long>(n), f.end());
      f = file_of(t2, data);
      break;
    }
    case 6: {  // insert random bytes
      const size_t at = g.below(f.size() + 1);
      const size_t k = 1 + g.below(16);
      for (size_t i = 0; i < k; ++i) f.insert(f.begin() + static_cast<long>(at), static_cast<uint8_t>(g.next()));
      break;
    }
    case 7: {  // delete a range
      if (f.empty()) return;
      const size_t b = g.below(f.size()), e = std::min(f.size(), b + 1 + g.below(16));
      f.erase(f.begin() + static_cast<long>(b), f.begin() + static_cast<long>(e));
      break;
    }
    default: {  // append junk to the data section
      const size_t k = g.below(64);
      for (size_t i = 0; i < k; ++i) f.push_back(static_cast<uint8_t>(g.next()));
      break;
    }
  }
}

int write_corpus(const std::string& dir) {
  int i = 0;
  for (const Bytes& s : seeds()) {
    const std::string path = dir + "/seed" + std::to_string(i++) + ".safetensors";
    std::ofstream out(path, std::ios::binary);
    out.write(reinterpret_cast<const char*>(s.data()), static_cast<std::streamsize>(s.size()));
    if (!out) {
      std::fprintf(stderr, "cannot write %s\n", path.c_str());
      return 1;
    }
  }
  std::printf("wrote %d seed files to %s\n", i, dir.c_str());
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc == 3 && std::string(argv[1]) == "--write-corpus") return write_corpus(argv[2]);
  const long iterations = argc > 1 ? std::atol(argv[1]) : 20000;
  Gen g{argc > 2 ? std::strtoull(argv[2], nullptr, 10) : 12345};
  const std::vector<Bytes> base = seeds();
  const auto t0 = std::chrono::steady_clock::now();
  long parsed = 0;
  Bytes f;
  for (long it = 0; it < iterations; ++it) {
    if (g.chance(15)) {
      f = random_file(g);
    } else {
      f = base[g.below(base.size())];
    }
    const int k = static_cast<int>(g.below(4));  // 0..3 stacked mutations
    for (int m = 0; m < k; ++m) mutate(f, g);
    try {
      LLVMFuzzerTestOneInput(f.data(), f.size());
      try {
        SafeTensors::parse(std::span<const uint8_t>(f), "count");
        ++parsed;
      } catch (const pony::Error&) {
      }
    } catch (const std::exception& e) {
      std::ofstream("fuzz_safetensors_crash.bin", std::ios::binary)
          .write(reinterpret_cast<const char*>(f.data()), static_cast<std::streamsize>(f.size()));
      std::fprintf(stderr, "fuzz_safetensors: input %ld threw %s (saved as fuzz_safetensors_crash.bin)\n", it,
                   e.what());
      return 1;
    }
  }
  const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  std::printf("fuzz_safetensors: %ld inputs (%ld accepted, %ld rejected) in %.2f s, no failure\n", iterations, parsed,
              iterations - parsed, secs);
  return 0;
}

#endif  // PONY_LIBFUZZER
