// run_config_errors_test.cpp: bad configuration files through the library (the CLI has no
// `pony train` yet): every one throws pony::Error naming the file and the field, including the
// inputs the fuzzer found (a zero head count trapped with SIGFPE; out-of-range and fractional
// integers were silently truncated).
#include <gtest/gtest.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>

#include <unistd.h>

#include "autodiff/error.h"
#include "core/config/run_config.h"

namespace pony::config {
namespace {

// The pony::Error message of loading `json` from a file, or "" when it loads.
std::string error_of_file(const std::string& json) {
  // CTest runs the tests of this file in parallel processes: one file name per process.
  const std::filesystem::path path =
      std::filesystem::path(testing::TempDir()) / (std::to_string(getpid()) + "_bad_input_config.json");
  std::ofstream(path) << json;
  try {
    load_config_file(path.string());
  } catch (const pony::Error& e) {
    std::filesystem::remove(path);
    return e.what();
  }
  std::filesystem::remove(path);
  return "";
}

void expect_names(const std::string& json, std::initializer_list<const char*> parts) {
  const std::string what = error_of_file(json);
  ASSERT_FALSE(what.empty()) << json << " was accepted";
  EXPECT_NE(what.find("bad_input_config.json"), std::string::npos) << what;
  for (const char* p : parts) EXPECT_NE(what.find(p), std::string::npos) << json << ": '" << what << "' lacks " << p;
}

TEST(BadConfig, UnknownKeysNameTheirPath) {
  expect_names(R"({"sdf": {"widht": 3}})", {"sdf.widht", "unknown"});
  expect_names(R"({"no_such_section": {}})", {"no_such_section"});
  expect_names(R"({"train": {"pretrain": {"lr": 1e-3, "steps": 4}}})", {"train.pretrain.steps"});
}

TEST(BadConfig, WrongTypesNameTheField) {
  expect_names(R"({"sdf": {"width": "wide"}})", {"sdf.width"});
  expect_names(R"({"sdf": {"symmetric": 1}})", {"sdf.symmetric"});
  expect_names(R"({"loss": {"mask": "10"}})", {"loss.mask"});
  expect_names(R"({"sdf": 3})", {"sdf"});
  expect_names(R"({"render": {"mask": 1}})", {"render.mask"});
  expect_names(R"({"pose": {"translation_limit": [1, 2]}})", {"pose.translation_limit"});
}

TEST(BadConfig, IntegersOutOfRangeOrFractionalAreRefused) {
  expect_names(R"({"sdf": {"width": 4294967297}})", {"sdf.width", "integer"});  // was read as 1
  expect_names(R"({"sdf": {"width": 64.5}})", {"sdf.width", "integer"});        // was read as 64
  expect_names(R"({"train": {"seed": -1}})", {"train.seed", "integer"});       // was 2^64 - 1
  expect_names(R"({"train": {"pretrain": {"iterations": 1e30}}})", {"train.pretrain.iterations"});
  // In range still loads.
  EXPECT_EQ(error_of_file(R"({"sdf": {"width": 64}, "train": {"seed": 18446744073709551615}})"), "");
}

TEST(BadConfig, ZeroHeadsIsAnErrorNotATrap) {
  expect_names(R"({"articulation": {"heads": 0}})", {"articulation.heads"});
  expect_names(R"({"vae": {"heads": 0}})", {"vae.heads"});
  expect_names(R"({"articulation": {"image_tokens": -1}})", {"articulation.image_tokens"});
  expect_names(R"({"articulation": {"image_tokens": 65}})", {"articulation.image_tokens"});
}

TEST(BadConfig, MalformedJsonAndMissingFile) {
  expect_names(R"({"sdf": {"width": 3})", {"not valid JSON"});
  expect_names("", {"not valid JSON"});
  expect_names("[1, 2]", {"JSON object"});
  try {
    load_config_file("/no/such/config.json");
    FAIL() << "missing file accepted";
  } catch (const pony::Error& e) {
    EXPECT_NE(std::string(e.what()).find("/no/such/config.json"), std::string::npos);
  }
}

}  // namespace
}  // namespace pony::config
