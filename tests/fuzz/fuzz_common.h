// fuzz_common.h: the shared half of the tests/fuzz targets: a deterministic mutation driver, seed
// corpus writing, temp files for parsers that only read files, and an allocation cap.
//
// A target file defines `bool fuzz_one(data, size)` (true: accepted; catches pony::Error only),
// PONY_FUZZ_LIBFUZZER_ENTRY(fuzz_one) (libFuzzer's entry point calling it) and, outside
// PONY_LIBFUZZER, a seed list and `main` calling fuzz_main(...). The same file then builds either
// - plain (CTest): `fuzz_<x> [iterations] [seed]` mutates the seeds (byte edits, truncation,
//   little-endian counts and textual numbers swapped for absurd values or other JSON types,
//   dictionary tokens, splices) and runs the target on each; any exception other than
//   pony::Error, a fatal signal, or one allocation above kFuzzAllocationCap bytes fails the run,
//   saving the input as fuzz_<x>_crash.bin in the working directory. `--write-corpus DIR` writes
//   the seeds; `--replay FILE...` runs given files.
// - libFuzzer (clang, -DPONY_LIBFUZZER -fsanitize=fuzzer,...): see tests/fuzz/run_libfuzzer.sh.
//   There an uncaught exception aborts, and -malloc_limit_mb / -rss_limit_mb bound memory.
#pragma once
#include <algorithm>
#include <chrono>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <exception>
#include <filesystem>
#include <fstream>
#include <new>
#include <string>
#include <vector>

#include <fcntl.h>
#include <csignal>
#include <unistd.h>

namespace pony::fuzz {

using Bytes = std::vector<uint8_t>;

inline Bytes bytes_of(const std::string& s) { return Bytes(s.begin(), s.end()); }

// A per-process scratch file for parsers that only read paths. Its name keeps `name`'s extension
// (some readers dispatch on it). The directory is $PONY_FUZZ_TMP, else /dev/shm when present
// (rewriting a file on a disk file system can cost milliseconds: ext4 flushes on truncation),
// else /tmp.
inline const std::filesystem::path& scratch_dir() {
  // Leaked on purpose: the atexit handler is registered while this is built, so it would run
  // after a static path had been destroyed.
  static const std::filesystem::path* dir = [] {
    const char* env = std::getenv("PONY_FUZZ_TMP");
    std::error_code ec;
    const std::filesystem::path base = env && *env                                  ? env
                                       : std::filesystem::is_directory("/dev/shm", ec) ? "/dev/shm"
                                                                                       : "/tmp";
    auto* d = new std::filesystem::path(base / ("pony_fuzz_" + std::to_string(static_cast<long>(getpid()))));
    std::filesystem::create_directories(*d);
    std::atexit([] {
      std::error_code ec2;
      std::filesystem::remove_all(scratch_dir(), ec2);
    });
    return d;
  }();
  return *dir;
}
inline std::filesystem::path scratch_path(const std::string& name) { return scratch_dir() / name; }
inline std::filesystem::path write_scratch(const std::string& name, const uint8_t* data, size_t size) {
  const std::filesystem::path p = scratch_path(name);
  std::ofstream out(p, std::ios::binary | std::ios::trunc);
  out.write(reinterpret_cast<const char*>(data), static_cast<std::streamsize>(size));
  out.close();
  if (!out) {
    std::fprintf(stderr, "fuzz: cannot write scratch file %s\n", p.string().c_str());
    std::abort();
  }
  return p;
}

[[noreturn]] inline void violated(const char* target, const std::string& what) {
  std::fprintf(stderr, "%s: parser guarantee violated: %s\n", target, what.c_str());
  std::abort();
}

// splitmix64: a tiny deterministic generator independent of the library under test.
struct Gen {
  uint64_t s;
  uint64_t next() {
    uint64_t z = (s += 0x9e3779b97f4a7c15ull);
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ull;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebull;
    return z ^ (z >> 31);
  }
  uint64_t below(uint64_t n) { return n ? next() % n : 0; }
  bool chance(int percent) { return below(100) < static_cast<uint64_t>(percent); }
};

// Values that break size arithmetic: around 0, powers of two, sign and width boundaries.
inline uint32_t interesting_u32(Gen& g) {
  static const uint32_t v[] = {0, 1, 2, 3, 4, 7, 8, 16, 124, 127, 128, 254, 255, 256, 0x7fff, 0x8000, 0xffff,
                               0x10000, 16384, 16385, 0x7fffffff, 0x80000000u, 0xfffffffeu, 0xffffffffu,
                               0x3f800000u /* 1.0f */, 0x7f800000u /* inf */, 0x7fc00000u /* nan */};
  return v[g.below(std::size(v))];
}
inline const char* interesting_number(Gen& g) {
  static const char* const v[] = {"0", "1", "-1", "2", "3", "7", "255", "256", "16384", "4294967296",
                                  "9223372036854775807", "9223372036854775808", "-9223372036854775809",
                                  "18446744073709551616", "1e400", "-1e400", "1e-400", "nan", "inf", "1.5",
                                  "-0", "0x10", "99999999999999999999999", "2147483648", "-2147483649",
                                  // type swaps for JSON fields
                                  "\"1\"", "null", "true", "[]", "{}", "[1]"};
  return v[g.below(std::size(v))];
}

// Structure-blind mutations, plus number swaps that keep the rest of the input intact (the
// mutations that reach past the first validity checks). `dict` holds format tokens (keys,
// tags, magics) to insert or overwrite with.
inline void mutate(Bytes& f, Gen& g, const std::vector<std::string>& dict) {
  switch (g.below(12)) {
    case 0: {  // bit flips
      if (f.empty()) return;
      const int k = 1 + static_cast<int>(g.below(8));
      for (int i = 0; i < k; ++i) f[g.below(f.size())] ^= static_cast<uint8_t>(1u << g.below(8));
      break;
    }
    case 1: {  // special bytes
      static const char special[] = {0, '"', '<', '>', '/', '=', '[', ']', '{', '}', ',', ':', '-', '.', '9',
                                     '\\', ' ', '\n', '\x7f', '\xff', '\x80', 'e', '&'};
      if (f.empty()) return;
      const int k = 1 + static_cast<int>(g.below(4));
      for (int i = 0; i < k; ++i) f[g.below(f.size())] = static_cast<uint8_t>(special[g.below(sizeof special)]);
      break;
    }
    case 2:  // truncation
      f.resize(g.below(f.size() + 1));
      break;
    case 3: {  // a little-endian u32 (counts, sizes, dimensions) set to an interesting value
      if (f.size() < 4) return;
      size_t at = g.below(f.size() - 3);
      if (g.chance(70)) at &= ~size_t(3);
      const uint32_t v = g.chance(20) ? static_cast<uint32_t>(g.next()) : interesting_u32(g);
      for (int k = 0; k < 4; ++k) f[at + static_cast<size_t>(k)] = static_cast<uint8_t>(v >> (8 * k));
      break;
    }
    case 4: {  // a textual number replaced
      std::vector<size_t> starts;
      for (size_t i = 0; i < f.size(); ++i)
        if (((f[i] >= '0' && f[i] <= '9') || f[i] == '-') && (i == 0 || f[i - 1] < '0' || f[i - 1] > '9'))
          starts.push_back(i);
      if (starts.empty()) return;
      const size_t b = starts[g.below(starts.size())];
      size_t e = b + 1;
      while (e < f.size() && ((f[e] >= '0' && f[e] <= '9') || f[e] == '.' || f[e] == 'e')) ++e;
      const std::string rep = interesting_number(g);
      f.erase(f.begin() + static_cast<long>(b), f.begin() + static_cast<long>(e));
      f.insert(f.begin() + static_cast<long>(b), rep.begin(), rep.end());
      break;
    }
    case 5: {  // a dictionary token inserted
      if (dict.empty()) return;
      const std::string& t = dict[g.below(dict.size())];
      const size_t at = g.below(f.size() + 1);
      f.insert(f.begin() + static_cast<long>(at), t.begin(), t.end());
      break;
    }
    case 6: {  // a dictionary token overwriting bytes
      if (dict.empty() || f.empty()) return;
      const std::string& t = dict[g.below(dict.size())];
      const size_t at = g.below(f.size());
      for (size_t i = 0; i < t.size() && at + i < f.size(); ++i) f[at + i] = static_cast<uint8_t>(t[i]);
      break;
    }
    case 7: {  // random bytes inserted
      const size_t at = g.below(f.size() + 1);
      const size_t k = 1 + g.below(16);
      for (size_t i = 0; i < k; ++i) f.insert(f.begin() + static_cast<long>(at), static_cast<uint8_t>(g.next()));
      break;
    }
    case 8: {  // a range deleted
      if (f.empty()) return;
      const size_t b = g.below(f.size()), e = std::min(f.size(), b + 1 + g.below(32));
      f.erase(f.begin() + static_cast<long>(b), f.begin() + static_cast<long>(e));
      break;
    }
    case 9: {  // a range duplicated (repeated elements, nested tags)
      if (f.empty()) return;
      const size_t b = g.below(f.size()), e = std::min(f.size(), b + 1 + g.below(64));
      const Bytes piece(f.begin() + static_cast<long>(b), f.begin() + static_cast<long>(e));
      const size_t at = g.below(f.size() + 1);
      f.insert(f.begin() + static_cast<long>(at), piece.begin(), piece.end());
      break;
    }
    case 10: {  // a float at an aligned offset made non-finite or huge
      if (f.size() < 4) return;
      const size_t at = g.below(f.size() - 3) & ~size_t(3);
      static const float v[] = {0.f, -0.f, 1e30f, -1e30f, 1e-40f, 2.f, 0.5f};
      uint32_t bits;
      if (g.chance(50)) {
        bits = g.chance(50) ? 0x7f800000u : 0x7fc00001u;
      } else {
        std::memcpy(&bits, &v[g.below(std::size(v))], 4);
      }
      for (int k = 0; k < 4; ++k) f[at + static_cast<size_t>(k)] = static_cast<uint8_t>(bits >> (8 * k));
      break;
    }
    default: {  // junk appended
      const size_t k = g.below(64);
      for (size_t i = 0; i < k; ++i) f.push_back(static_cast<uint8_t>(g.next()));
      break;
    }
  }
}

// The plain build's allocation cap (fuzz_alloc_guard.cpp replaces operator new): no input of a
// few KB needs this much at once, so a larger request means a size taken from the input
// unchecked. The request throws std::bad_alloc and sets the flag, so a parser that swallows the
// exception is still caught. Sanitizer and libFuzzer builds bound memory their own way.
constexpr size_t kFuzzAllocationCap = size_t(256) << 20;
inline bool g_allocation_cap_hit = false;

struct Target {
  const char* name;        // e.g. "fuzz_pmd": messages and the crash file name
  const char* extension;   // of the seed files, e.g. ".pmd"
  bool (*one)(const uint8_t*, size_t);  // true: the input was accepted
  std::vector<Bytes> (*seeds)();
  std::vector<std::string> dict;
};

// False on a failure; `accepted` counts the inputs the parser took.
inline bool run_one(const Target& t, const Bytes& f, const std::string& where, long* accepted = nullptr) {
  try {
    g_allocation_cap_hit = false;
    const bool ok = t.one(f.data(), f.size());
    if (accepted && ok) ++*accepted;
    if (!g_allocation_cap_hit) return true;
    std::fprintf(stderr, "%s: %s asked for more than %zu MB at once and hid the failure\n", t.name, where.c_str(),
                 kFuzzAllocationCap >> 20);
    return false;
  } catch (const std::bad_alloc&) {
    std::fprintf(stderr, "%s: %s: an allocation over %zu MB or bad_alloc (a size taken from the input unchecked?)\n",
                 t.name, where.c_str(), kFuzzAllocationCap >> 20);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "%s: %s threw a non-pony exception: %s\n", t.name, where.c_str(), e.what());
  } catch (...) {
    std::fprintf(stderr, "%s: %s threw a non-std exception\n", t.name, where.c_str());
  }
  return false;
}

inline int write_corpus(const Target& t, const std::string& dir) {
  std::filesystem::create_directories(dir);
  int i = 0;
  for (const Bytes& s : t.seeds()) {
    char name[32];
    std::snprintf(name, sizeof name, "seed%02d", i++);
    const std::string path = dir + "/" + name + t.extension;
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

inline Bytes read_all(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return Bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
}

// A signal (SIGFPE, SIGSEGV, abort from a violated guarantee) kills the driver before it can
// save the input, so the handler writes it, with async-signal-safe calls only.
inline const Bytes* g_current_input = nullptr;
inline char g_crash_name[256] = "fuzz_crash.bin";
inline void save_on_signal(int sig) {
  if (g_current_input) {
    const int fd = open(g_crash_name, O_WRONLY | O_CREAT | O_TRUNC, 0644);
    if (fd >= 0) {
      if (write(fd, g_current_input->data(), g_current_input->size()) < 0) {
      }
      close(fd);
    }
    static const char msg[] = "fuzz: fatal signal; the input is saved as the crash file\n";
    if (write(2, msg, sizeof msg - 1) < 0) {
    }
  }
  std::signal(sig, SIG_DFL);
  std::raise(sig);
}

inline int fuzz_main(int argc, char** argv, const Target& t) {
  std::snprintf(g_crash_name, sizeof g_crash_name, "%s_crash.bin", t.name);
  for (int sig : {SIGFPE, SIGSEGV, SIGBUS, SIGILL, SIGABRT}) std::signal(sig, save_on_signal);
  const std::vector<std::string> args(argv + 1, argv + argc);
  if (args.size() == 2 && args[0] == "--write-corpus") return write_corpus(t, args[1]);
  if (!args.empty() && args[0] == "--replay") {
    for (size_t i = 1; i < args.size(); ++i)
      if (!run_one(t, read_all(args[i]), args[i])) return 1;
    std::printf("%s: replayed %zu files, no failure\n", t.name, args.size() - 1);
    return 0;
  }
  const long iterations = !args.empty() ? std::atol(args[0].c_str()) : 5000;
  Gen g{args.size() > 1 ? std::strtoull(args[1].c_str(), nullptr, 10) : 12345};
  const std::vector<Bytes> base = t.seeds();
  if (base.empty()) return 1;
  // Every seed must be accepted, or the mutations start from already-rejected inputs.
  for (size_t i = 0; i < base.size(); ++i) {
    long ok = 0;
    if (!run_one(t, base[i], "seed " + std::to_string(i), &ok)) return 1;
    if (!ok) {
      std::fprintf(stderr, "%s: seed %zu is rejected by the parser\n", t.name, i);
      return 1;
    }
  }
  const auto t0 = std::chrono::steady_clock::now();
  double slowest = 0;
  long accepted = 0;
  Bytes f;
  for (long it = 0; it < iterations; ++it) {
    f = base[g.below(base.size())];
    if (g.chance(10)) {  // splice: the head of one seed and the tail of another
      const Bytes& o = base[g.below(base.size())];
      const size_t cut = g.below(f.size() + 1), from = g.below(o.size() + 1);
      f.resize(cut);
      f.insert(f.end(), o.begin() + static_cast<long>(from), o.end());
    }
    const int k = 1 + static_cast<int>(g.below(4));  // 1..4 stacked mutations
    for (int m = 0; m < k; ++m) mutate(f, g, t.dict);
    g_current_input = &f;
    const auto s0 = std::chrono::steady_clock::now();
    if (!run_one(t, f, "input " + std::to_string(it), &accepted)) {
      const std::string crash = std::string(t.name) + "_crash.bin";
      std::ofstream(crash, std::ios::binary)
          .write(reinterpret_cast<const char*>(f.data()), static_cast<std::streamsize>(f.size()));
      std::fprintf(stderr, "%s: saved the input as %s (seed %s)\n", t.name, crash.c_str(),
                   args.size() > 1 ? args[1].c_str() : "12345");
      return 1;
    }
    slowest = std::max(slowest, std::chrono::duration<double>(std::chrono::steady_clock::now() - s0).count());
  }
  const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  std::printf("%s: %ld inputs from %zu seeds (%ld accepted) in %.2f s (slowest %.1f ms), no failure\n", t.name,
              iterations, base.size(), accepted, secs, slowest * 1e3);
  return 0;
}

}  // namespace pony::fuzz

// libFuzzer's entry point, running `fn` (a target's fuzz_one) on each input.
#define PONY_FUZZ_LIBFUZZER_ENTRY(fn)                                        \
  extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) { \
    fn(data, size);                                                          \
    return 0;                                                                \
  }
