// safetensors_test.cpp: round trips, F16/BF16 decoding against known bit patterns, a table of
// malformed files each rejected with a message naming the problem, and the atomic writer.
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/resource.h>
#include <unistd.h>

#include <bit>
#include <cmath>
#include <cstring>
#include <fstream>
#include <limits>
#include <string>
#include <vector>

#include "nn/safetensors.h"
#include "tests/common/temp_dir.h"
#include "error_of.h"

namespace pony {
namespace {

using test::TempDir;

using test::error_of;

// A file from a header text and data bytes; `n` overrides the stored header length.
std::vector<uint8_t> make_file(const std::string& header, const std::vector<uint8_t>& data = {},
                               std::optional<uint64_t> n = std::nullopt) {
  std::vector<uint8_t> f(8 + header.size() + data.size());
  const uint64_t len = n.value_or(header.size());
  for (int i = 0; i < 8; ++i) f[static_cast<size_t>(i)] = static_cast<uint8_t>(len >> (8 * i));
  std::copy(header.begin(), header.end(), f.begin() + 8);
  std::copy(data.begin(), data.end(), f.begin() + 8 + static_cast<long>(header.size()));
  return f;
}

std::vector<uint8_t> read_file(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return std::vector<uint8_t>(std::istreambuf_iterator<char>(in), {});
}

std::vector<uint8_t> u16_bytes(std::initializer_list<uint16_t> v) {
  std::vector<uint8_t> b;
  for (uint16_t x : v) {
    b.push_back(static_cast<uint8_t>(x & 0xff));
    b.push_back(static_cast<uint8_t>(x >> 8));
  }
  return b;
}

TEST(SafeTensors, RoundTripOfSeveralTensorsWithMetadata) {
  TempDir dir;
  Rng rng(7);
  const Tensor a = Tensor::randn(Shape{3, 4}, rng);
  const Tensor b = Tensor::randn(Shape{2, 1, 5}, rng);
  const Tensor s(Shape{}, {real(-1.25)});      // 0-dim
  const Tensor empty(Shape{0, 3});              // no bytes
  const Tensor c = Tensor::randn(Shape{17}, rng);
  SafeTensorsWriter w;
  w.add("blocks.0.weight", a);
  w.add("blocks.0.bias", b);
  w.add("scalar", s);
  w.add("empty", empty);
  w.add("c64", c, DType::F64);
  w.set_metadata("format", "test");
  w.set_metadata("note", "quotes \" and\nnewlines, unicode \xc3\xa9");
  w.set_metadata("format", "test2");  // replaces
  const std::string path = dir.file("t.safetensors");
  w.write(path);

  const std::vector<uint8_t> bytes = read_file(path);
  EXPECT_EQ(bytes, w.to_bytes());
  uint64_t n = 0;
  std::memcpy(&n, bytes.data(), 8);
  EXPECT_EQ((8 + n) % 8, 0u) << "data section must be 8-byte aligned";

  const SafeTensors st = SafeTensors::load(path);
  EXPECT_EQ(st.metadata().size(), 2u);
  EXPECT_EQ(st.metadata("format"), "test2");
  EXPECT_EQ(st.metadata("note"), "quotes \" and\nnewlines, unicode \xc3\xa9");
  ASSERT_EQ(st.entries().size(), 5u);
  EXPECT_EQ(st.entries()[0].name, "blocks.0.weight");  // file order
  EXPECT_EQ(st.entry("blocks.0.weight").dtype, DType::F32);
  EXPECT_EQ(st.entry("c64").dtype, DType::F64);
  EXPECT_EQ(st.entry("blocks.0.bias").shape, (std::vector<int64_t>{2, 1, 5}));
  auto expect_same = [&](const char* name, const Tensor& want) {
    const Tensor got = st.tensor(name);
    ASSERT_EQ(got.shape(), want.shape()) << name;
    for (int64_t i = 0; i < want.numel(); ++i) {
      // F32 stores `real` exactly in the float build; F64 in both builds.
      const real w = st.entry(name).dtype == DType::F32 ? static_cast<real>(static_cast<float>(want[i])) : want[i];
      const real g = got[i];
      ASSERT_EQ(std::memcmp(&g, &w, sizeof(real)), 0) << name << "[" << i << "]";
    }
  };
  expect_same("blocks.0.weight", a);
  expect_same("blocks.0.bias", b);
  expect_same("scalar", s);
  expect_same("empty", empty);
  expect_same("c64", c);
  EXPECT_EQ(st.tensor("scalar").ndim(), 0);
  EXPECT_EQ(st.raw("blocks.0.weight").size(), 48u);

  // The memory-buffer API sees the same file.
  const SafeTensors mem = SafeTensors::parse(std::span<const uint8_t>(bytes), "buffer");
  EXPECT_EQ(mem.tensor("c64")[3], c[3]);
  EXPECT_NE(error_of([&] { mem.tensor("nope"); }).find("safetensors 'buffer': no tensor named 'nope'"),
            std::string::npos);
  std::vector<real> out(5);
  EXPECT_NE(error_of([&] { mem.read_into("blocks.0.weight", out); }).find("12 elements"), std::string::npos);
}

TEST(SafeTensors, WriterRejectsBadInput) {
  SafeTensorsWriter w;
  const Tensor t(Shape{2});
  w.add("a", t);
  EXPECT_NE(error_of([&] { w.add("a", t); }).find("duplicate tensor name 'a'"), std::string::npos);
  EXPECT_NE(error_of([&] { w.add("", t); }).find("empty"), std::string::npos);
  EXPECT_NE(error_of([&] { w.add("__metadata__", t); }).find("reserved"), std::string::npos);
  EXPECT_NE(error_of([&] { w.add("h", t, DType::F16); }).find("cannot write F16"), std::string::npos);
  EXPECT_NE(error_of([&] { w.add("s", Shape{3}, t.values()); }).find("shape [3] but 2 values"), std::string::npos);
  SafeTensorsWriter bad;
  bad.set_metadata("k", std::string("\xff\xfe"));
  EXPECT_NE(error_of([&] { bad.to_bytes(); }).find("UTF-8"), std::string::npos);
}

TEST(SafeTensors, F16DecodesKnownBitPatterns) {
  EXPECT_EQ(f16_to_float(0x3C00), 1.0f);
  EXPECT_EQ(f16_to_float(0xC000), -2.0f);
  EXPECT_EQ(f16_to_float(0x3555), 0.333251953125f);
  EXPECT_EQ(f16_to_float(0x7BFF), 65504.0f);                  // largest finite
  EXPECT_EQ(f16_to_float(0x0400), std::ldexp(1.0f, -14));     // smallest normal
  EXPECT_EQ(f16_to_float(0x0001), std::ldexp(1.0f, -24));     // smallest subnormal
  EXPECT_EQ(f16_to_float(0x03FF), std::ldexp(1023.0f, -24));  // largest subnormal
  EXPECT_EQ(f16_to_float(0x8001), -std::ldexp(1.0f, -24));
  EXPECT_EQ(f16_to_float(0x0000), 0.0f);
  EXPECT_TRUE(std::signbit(f16_to_float(0x8000)));
  EXPECT_EQ(f16_to_float(0x7C00), std::numeric_limits<float>::infinity());
  EXPECT_EQ(f16_to_float(0xFC00), -std::numeric_limits<float>::infinity());
  EXPECT_TRUE(std::isnan(f16_to_float(0x7E00)));
  EXPECT_TRUE(std::isnan(f16_to_float(0xFC01)));
#ifdef __FLT16_MAX__
  // Every pattern against the compiler's own conversion (NaNs compared as NaN).
  for (uint32_t h = 0; h < 65536; ++h) {
    const float want = static_cast<float>(std::bit_cast<_Float16>(static_cast<uint16_t>(h)));
    const float got = f16_to_float(static_cast<uint16_t>(h));
    if (std::isnan(want)) {
      ASSERT_TRUE(std::isnan(got)) << std::hex << h;
    } else {
      ASSERT_EQ(std::bit_cast<uint32_t>(got), std::bit_cast<uint32_t>(want)) << std::hex << h;
    }
  }
#endif
}

TEST(SafeTensors, BF16DecodesKnownBitPatterns) {
  EXPECT_EQ(bf16_to_float(0x3F80), 1.0f);
  EXPECT_EQ(bf16_to_float(0xC000), -2.0f);
  EXPECT_EQ(bf16_to_float(0x4049), 3.140625f);
  EXPECT_EQ(bf16_to_float(0x0080), std::numeric_limits<float>::min());  // smallest normal
  EXPECT_EQ(bf16_to_float(0x0001), std::ldexp(1.0f, -133));             // smallest subnormal
  EXPECT_EQ(bf16_to_float(0x7F80), std::numeric_limits<float>::infinity());
  EXPECT_EQ(bf16_to_float(0xFF80), -std::numeric_limits<float>::infinity());
  EXPECT_TRUE(std::isnan(bf16_to_float(0x7FC0)));
  EXPECT_EQ(bf16_to_float(0x7F7F), std::ldexp(255.0f, 127 - 7));  // largest finite
}

TEST(SafeTensors, ReadsF16AndBF16TensorsFromAFile) {
  const std::vector<uint8_t> data = [] {
    auto d = u16_bytes({0x3C00, 0xC000, 0x0001, 0x7C00});  // F16 at [0, 8)
    auto e = u16_bytes({0x3F80, 0x4049});                  // BF16 at [8, 12)
    d.insert(d.end(), e.begin(), e.end());
    return d;
  }();
  const std::string h =
      R"({"h":{"dtype":"F16","shape":[2,2],"data_offsets":[0,8]},"b":{"dtype":"BF16","shape":[2],"data_offsets":[8,12]}})";
  const SafeTensors st = SafeTensors::parse(make_file(h, data), "mixed");
  const Tensor t = st.tensor("h");
  EXPECT_EQ(t.shape(), (Shape{2, 2}));
  EXPECT_EQ(t[0], real(1));
  EXPECT_EQ(t[1], real(-2));
  EXPECT_EQ(t[2], static_cast<real>(std::ldexp(1.0f, -24)));
  EXPECT_TRUE(std::isinf(t[3]));
  const Tensor b = st.tensor("b");
  EXPECT_EQ(b[0], real(1));
  EXPECT_EQ(b[1], real(3.140625));
}

TEST(SafeTensors, OtherDtypesAreListedButNotRead) {
  const std::string h = R"({"ids":{"dtype":"I64","shape":[2],"data_offsets":[0,16]}})";
  const SafeTensors st = SafeTensors::parse(make_file(h, std::vector<uint8_t>(16, 0)), "ints");
  EXPECT_EQ(st.entry("ids").dtype, DType::I64);
  const std::string e = error_of([&] { st.tensor("ids"); });
  EXPECT_NE(e.find("'ints'"), std::string::npos) << e;
  EXPECT_NE(e.find("tensor 'ids'"), std::string::npos) << e;
  EXPECT_NE(e.find("I64 cannot be read"), std::string::npos) << e;
}

TEST(SafeTensors, ZeroSizeTensorsAndGapsAreAccepted) {
  // Empty tensors occupy no bytes; unused bytes between tensors are allowed.
  const std::string h =
      R"({"e":{"dtype":"F32","shape":[0,4],"data_offsets":[4,4]},"a":{"dtype":"F32","shape":[1],"data_offsets":[0,4]},"b":{"dtype":"F32","shape":[1],"data_offsets":[8,12]}})";
  const SafeTensors st = SafeTensors::parse(make_file(h, std::vector<uint8_t>(16, 0)));
  EXPECT_EQ(st.tensor("e").numel(), 0);
  EXPECT_EQ(st.tensor("b").numel(), 1);
}

struct Malformed {
  const char* what;
  std::vector<uint8_t> bytes;
  std::vector<std::string> expect;  // substrings of the message
};

TEST(SafeTensors, MalformedFilesGiveErrorsNamingTheProblem) {
  const std::vector<uint8_t> d16(16, 0);
  auto entry = [](const std::string& name, const std::string& body) { return "{\"" + name + "\":{" + body + "}}"; };
  const std::string good = R"("dtype":"F32","shape":[2],"data_offsets":[0,8])";
  std::vector<uint8_t> truncated = make_file(entry("w", good), std::vector<uint8_t>(8, 0));
  truncated.resize(truncated.size() - 3);
  std::vector<uint8_t> cut_header = make_file(entry("w", good), std::vector<uint8_t>(8, 0));
  cut_header.resize(20);
  const std::vector<Malformed> cases = {
      {"empty file", {}, {"0 bytes, too short"}},
      {"5 bytes", {1, 2, 3, 4, 5}, {"5 bytes, too short"}},
      {"header length beyond the file", make_file("{}", {}, 1000), {"header length 1000 exceeds the file size 10"}},
      {"header cut off", cut_header, {"exceeds the file size 20"}},
      {"absurd header length", make_file("{}", {}, uint64_t(1) << 62), {"exceeds the limit"}},
      {"bad JSON", make_file("{\"w\": {", d16), {"not valid JSON"}},
      {"trailing garbage", make_file("{} x", d16), {"not valid JSON"}},
      {"not an object", make_file("[1, 2]", d16), {"must be a JSON object"}},
      {"invalid UTF-8", make_file("{\"\xff\":1}", d16), {"not valid JSON"}},
      {"unknown dtype", make_file(entry("w", R"("dtype":"F99","shape":[2],"data_offsets":[0,8])"), d16),
       {"tensor 'w'", "field 'dtype'", "unknown dtype 'F99'"}},
      {"dtype not a string", make_file(entry("w", R"("dtype":4,"shape":[2],"data_offsets":[0,8])"), d16),
       {"tensor 'w'", "field 'dtype' must be a string"}},
      {"missing dtype", make_file(entry("w", R"("shape":[2],"data_offsets":[0,8])"), d16),
       {"tensor 'w'", "missing field 'dtype'"}},
      {"missing shape", make_file(entry("w", R"("dtype":"F32","data_offsets":[0,8])"), d16),
       {"tensor 'w'", "missing field 'shape'"}},
      {"missing offsets", make_file(entry("w", R"("dtype":"F32","shape":[2])"), d16),
       {"tensor 'w'", "missing field 'data_offsets'"}},
      {"shape not an array", make_file(entry("w", R"("dtype":"F32","shape":2,"data_offsets":[0,8])"), d16),
       {"tensor 'w'", "field 'shape' must be an array"}},
      {"negative dim", make_file(entry("w", R"("dtype":"F32","shape":[-2],"data_offsets":[0,8])"), d16),
       {"tensor 'w'", "field 'shape': dim 0 must be a non-negative integer"}},
      {"fractional dim", make_file(entry("w", R"("dtype":"F32","shape":[2, 1.5],"data_offsets":[0,8])"), d16),
       {"tensor 'w'", "dim 1 must be a non-negative integer"}},
      {"dim product overflows",
       make_file(entry("w", R"("dtype":"F32","shape":[4294967296,4294967296],"data_offsets":[0,8])"), d16),
       {"tensor 'w'", "overflows"}},
      {"byte count overflows",
       make_file(entry("w", R"("dtype":"F64","shape":[4611686018427387904],"data_offsets":[0,8])"), d16),
       {"tensor 'w'", "overflows"}},
      {"offsets not a pair", make_file(entry("w", R"("dtype":"F32","shape":[2],"data_offsets":[0])"), d16),
       {"tensor 'w'", "field 'data_offsets' must be an array [begin, end]"}},
      {"negative offset", make_file(entry("w", R"("dtype":"F32","shape":[2],"data_offsets":[-8,0])"), d16),
       {"tensor 'w'", "field 'data_offsets' must hold two non-negative integers"}},
      {"begin after end", make_file(entry("w", R"("dtype":"F32","shape":[2],"data_offsets":[8,0])"), d16),
       {"tensor 'w'", "begin 8 is after end 0"}},
      {"offsets out of range", make_file(entry("w", R"("dtype":"F32","shape":[2],"data_offsets":[12,20])"), d16),
       {"tensor 'w'", "end 20 is beyond the data section of 16 bytes"}},
      {"huge offsets",
       make_file(entry("w", R"("dtype":"F32","shape":[2],"data_offsets":[18446744073709551615,18446744073709551615])"),
                 d16),
       {"tensor 'w'", "data_offsets"}},
      {"truncated data", truncated, {"tensor 'w'", "beyond the data section of 5 bytes"}},
      {"wrong byte count", make_file(entry("w", R"("dtype":"F32","shape":[3],"data_offsets":[0,8])"), d16),
       {"tensor 'w'", "field 'data_offsets': 8 bytes, but shape [3] of F32 needs 12"}},
      {"overlap",
       make_file(R"({"a":{"dtype":"F32","shape":[2],"data_offsets":[0,8]},"b":{"dtype":"F32","shape":[2],"data_offsets":[4,12]}})",
                 d16),
       {"tensor 'b'", "overlap tensor 'a'"}},
      {"same range twice",
       make_file(R"({"a":{"dtype":"F32","shape":[2],"data_offsets":[0,8]},"b":{"dtype":"F16","shape":[4],"data_offsets":[0,8]}})",
                 d16),
       {"overlap"}},
      {"contained range",
       make_file(R"({"a":{"dtype":"F32","shape":[4],"data_offsets":[0,16]},"b":{"dtype":"F32","shape":[1],"data_offsets":[4,8]},"c":{"dtype":"F32","shape":[1],"data_offsets":[8,12]}})",
                 d16),
       {"overlap tensor 'a'"}},
      {"duplicate name",
       make_file(R"({"w":{"dtype":"F32","shape":[2],"data_offsets":[0,8]},"w":{"dtype":"F32","shape":[2],"data_offsets":[8,16]}})",
                 d16),
       {"tensor 'w'", "appears twice"}},
      {"duplicate field", make_file(entry("w", R"("dtype":"F32","dtype":"F32","shape":[2],"data_offsets":[0,8])"), d16),
       {"'dtype' appears twice"}},
      {"entry not an object", make_file(R"({"w":[1,2]})", d16), {"tensor 'w'", "entry must be an object"}},
      {"empty name", make_file(entry("", good), d16), {"empty name"}},
      {"metadata not an object", make_file(R"({"__metadata__":"x"})", d16), {"'__metadata__' must be an object"}},
      {"metadata value not a string", make_file(R"({"__metadata__":{"k":1}})", d16),
       {"'__metadata__'", "value of 'k' must be a string"}},
      {"deep nesting", make_file("{\"w\":" + std::string(100, '[') + std::string(100, ']') + "}", d16),
       {"nests deeper"}},
  };
  for (const Malformed& c : cases) {
    const std::string e = error_of([&] { SafeTensors::parse(std::span<const uint8_t>(c.bytes), "bad.safetensors"); });
    ASSERT_FALSE(e.empty()) << c.what << ": no error";
    EXPECT_NE(e.find("safetensors 'bad.safetensors'"), std::string::npos) << c.what << ": " << e;
    for (const std::string& s : c.expect) EXPECT_NE(e.find(s), std::string::npos) << c.what << ": " << e;
  }
}

TEST(SafeTensors, LoadErrorsNameThePath) {
  TempDir dir;
  const std::string missing = dir.file("missing.safetensors");
  EXPECT_NE(error_of([&] { SafeTensors::load(missing); }).find("'" + missing + "': cannot open"), std::string::npos);
  EXPECT_NE(error_of([&] { SafeTensors::load(dir.path().string()); }).find("not a regular file"), std::string::npos);
  const std::string bad = dir.file("bad.safetensors");
  std::ofstream(bad) << "xyz";
  EXPECT_NE(error_of([&] { SafeTensors::load(bad); }).find("'" + bad + "': file is 3 bytes"), std::string::npos);
}

// ---- atomic writes ----

SafeTensorsWriter small_writer(const Tensor& t) {
  SafeTensorsWriter w;
  w.add("t", t);
  return w;
}

TEST(SafeTensorsWrite, SuccessLeavesOnlyTheFile) {
  TempDir dir;
  const Tensor a(Shape{4}, {real(1), real(2), real(3), real(4)});
  const Tensor b(Shape{2}, {real(5), real(6)});
  small_writer(a).write(dir.file("x.safetensors"));
  small_writer(b).write(dir.file("x.safetensors"));  // replaces
  EXPECT_EQ(dir.list(), std::vector<std::string>{"x.safetensors"});
  EXPECT_EQ(SafeTensors::load(dir.file("x.safetensors")).tensor("t")[1], real(6));
}

TEST(SafeTensorsWrite, FailureMidWriteKeepsThePreviousFile) {
  // A file-size limit makes write() fail with EFBIG part-way through the data (works as root too).
  TempDir dir;
  const std::string path = dir.file("ckpt.safetensors");
  const Tensor old(Shape{2}, {real(1), real(2)});
  small_writer(old).write(path);
  const std::vector<uint8_t> before = read_file(path);

  const Tensor big(Shape{1 << 18});  // 1 MB of F32
  SafeTensorsWriter w;
  w.add("big", big);
  struct rlimit saved;
  ASSERT_EQ(getrlimit(RLIMIT_FSIZE, &saved), 0);
  auto old_handler = signal(SIGXFSZ, SIG_IGN);
  struct rlimit lim = saved;
  lim.rlim_cur = 64 * 1024;
  ASSERT_EQ(setrlimit(RLIMIT_FSIZE, &lim), 0);
  const std::string e = error_of([&] { w.write(path); });
  setrlimit(RLIMIT_FSIZE, &saved);
  signal(SIGXFSZ, old_handler);

  EXPECT_NE(e.find("cannot write '" + path + "'"), std::string::npos) << e;
  EXPECT_NE(e.find("write failed"), std::string::npos) << e;
  EXPECT_EQ(read_file(path), before);
  EXPECT_EQ(dir.list(), std::vector<std::string>{"ckpt.safetensors"}) << "temporary file left behind";
}

TEST(SafeTensorsWrite, UnwritableDirectoryKeepsThePreviousFile) {
  if (geteuid() == 0) GTEST_SKIP() << "root ignores directory permissions (see FailureMidWriteKeepsThePreviousFile)";
  TempDir dir;
  const std::string path = dir.file("x.safetensors");
  small_writer(Tensor(Shape{1}, {real(3)})).write(path);
  const std::vector<uint8_t> before = read_file(path);
  std::filesystem::permissions(dir.path(), std::filesystem::perms::owner_read | std::filesystem::perms::owner_exec);
  const std::string e = error_of([&] { small_writer(Tensor(Shape{1}, {real(4)})).write(path); });
  std::filesystem::permissions(dir.path(), std::filesystem::perms::owner_all);
  EXPECT_NE(e.find("cannot write '" + path + "'"), std::string::npos) << e;
  EXPECT_NE(e.find("Permission denied"), std::string::npos) << e;
  EXPECT_EQ(read_file(path), before);
}

TEST(SafeTensorsWrite, MissingDirectoryOrDirectoryInTheWay) {
  TempDir dir;
  const std::string nodir = dir.file("no/such/dir/x.safetensors");
  EXPECT_NE(error_of([&] { small_writer(Tensor(Shape{1})).write(nodir); }).find("No such file or directory"),
            std::string::npos);
  // The target is a non-empty directory: rename fails, the directory and its content stay.
  const std::string target = dir.file("d");
  std::filesystem::create_directory(target);
  std::ofstream(dir.file("d/keep")) << "k";
  const std::string e = error_of([&] { small_writer(Tensor(Shape{1})).write(target); });
  EXPECT_NE(e.find("rename failed"), std::string::npos) << e;
  EXPECT_TRUE(std::filesystem::exists(dir.file("d/keep")));
  EXPECT_EQ(dir.list(), std::vector<std::string>{"d"});
}

}  // namespace
}  // namespace pony
