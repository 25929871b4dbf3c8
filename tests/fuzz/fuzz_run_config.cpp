// fuzz_run_config.cpp: fuzz target for the RunConfig JSON parser (config::apply_json over the
// paper defaults). On success the result passes validate() and to_json's text applies back to
// the same configuration. pony::Error is the only acceptable failure (a JSON library exception
// escaping is a bug). Built plain (CTest driver) or with -DPONY_LIBFUZZER; see fuzz_common.h.
#include "autodiff/error.h"
#include "core/config/run_config.h"
#include "fuzz_common.h"

using pony::fuzz::violated;

namespace {

bool fuzz_one(const uint8_t* data, size_t size) {
  try {
    const pony::config::RunConfig c =
        pony::config::apply_json(pony::config::RunConfig{}, std::string(reinterpret_cast<const char*>(data), size),
                                 "fuzz.json");
    pony::config::validate(c);
    const std::string text = pony::config::to_json(c);
    if (pony::config::to_json(pony::config::apply_json(pony::config::RunConfig{}, text, "round trip")) != text)
      violated("fuzz_run_config", "to_json does not apply back to the same configuration");
    return true;
  } catch (const pony::Error&) {
    return false;
  }
}

}  // namespace

PONY_FUZZ_LIBFUZZER_ENTRY(fuzz_one)

#ifndef PONY_LIBFUZZER
namespace {

std::vector<pony::fuzz::Bytes> seeds() {
  using pony::fuzz::bytes_of;
  std::vector<pony::fuzz::Bytes> out;
  for (const std::string& name : pony::config::preset_names())
    out.push_back(bytes_of(pony::config::to_json(pony::config::preset_config(name))));
  out.push_back(bytes_of(R"({"preset": "tiny", "//": "comment", "sdf": {"grid_res": 32}, "train": {"seed": 7,
    "pretrain": {"iterations": 10, "lr": 0.001, "flip": true}}, "render": {"mask": "antialias"}})"));
  out.push_back(bytes_of(R"({"pose": {"translation_limit": [0.1, 0.1, 0.3]}, "skeleton": {"legs_to_body": [1, 2, 3, 4]},
    "encoder": {"kind": "conv"}, "loss": {"mask": 1.5, "rgb": 0}})"));
  out.push_back(bytes_of("{}"));
  return out;
}

}  // namespace

int main(int argc, char** argv) {
  return pony::fuzz::fuzz_main(argc, argv,
                               {"fuzz_run_config", ".json", fuzz_one, seeds,
                                {"\"preset\":", "\"tiny\"", "\"cpu\"", "\"paper\"", "\"//\":", "{}", "[]", "null", "true",
                                 "false", "\"\"", "1e999", "-1", "4294967296", "1.5", "\"sdf\":", "\"train\":",
                                 "\"seed\":", "[[[[[[[[", "\"\\ud800\""}});
}
#endif
