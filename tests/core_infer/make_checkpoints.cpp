// make_checkpoints.cpp DIR [PRESET]: writes DIR/vae (a model with the motion VAE, random
// weights, preset `tiny` unless given) and DIR/novae (without it) as run directories, for
// cli_sample.sh (and for timing `pony sample` at other presets by hand).
#include <cstdio>
#include <exception>
#include <string>

#include "tiny_checkpoint.h"

int main(int argc, char** argv) {
  if (argc != 2 && argc != 3) {
    std::fprintf(stderr, "usage: core_infer_make_checkpoints DIR [PRESET]\n");
    return 2;
  }
  try {
    const std::filesystem::path dir = argv[1];
    const std::string preset = argc == 3 ? argv[2] : "tiny";
    pony::test::save_tiny_model(dir / "vae", true, 3, preset);
    pony::test::save_tiny_model(dir / "novae", false, 3, preset);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "core_infer_make_checkpoints: %s\n", e.what());
    return 1;
  }
  return 0;
}
