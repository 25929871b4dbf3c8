// synth_test_util.h: a scratch directory for the core_synth tests and file comparison helpers.
#pragma once
#include <filesystem>
#include <fstream>
#include <iterator>
#include <random>
#include <string>
#include <unistd.h>

#include "tests/common/temp_dir.h"

namespace synth_test {

using ScratchDir = pony::test::TempDir;

inline std::string read_bytes(const std::filesystem::path& p) {
  std::ifstream in(p, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
}

}  // namespace synth_test
