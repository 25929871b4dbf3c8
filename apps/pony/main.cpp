// main.cpp: `pony <command> [args]`. Dispatches to the subcommands and maps errors to exit codes:
// pony::Error (bad input) -> 2, anything else -> 1.
#include <cstdio>
#include <exception>
#include <string>
#include <vector>

#include "autodiff/error.h"
#include "cli.h"

namespace {

struct Command {
  const char* name;
  int (*main)(const std::vector<std::string>&);
  const char* help;
};

const Command kCommands[] = {
    {"info", pony::cli::info_main, "build type, SIMD flags, threads, OpenCL platforms and devices"},
    {"gradcheck", pony::cli::gradcheck_main, "check every differentiable op against finite differences"},
    {"bench", pony::cli::bench_main, "run the benchmark suite (JSON with --json)"},
    {"prep", pony::cli::prep_main, "real video + per-frame masks -> dataset sequences (crops, filtering)"},
    {"features", pony::cli::features_main, "DINO ViT tokens and keys (.npy), or PCA feat16 PNGs of images"},
    {"train", pony::cli::train_main, "train the reconstruction model (pretrain, stage 1) into a run directory"},
    {"sample", pony::cli::sample_main, "sample motion sequences from a trained model (angles JSON + animated .glb)"},
    {"animate", pony::cli::animate_main, "one image -> reconstructed, animated animal (.glb, .mp4, PNG frames)"},
    {"export", pony::cli::export_main, "a run's checkpoint as a model directory (parameters and config, no optimizer)"},
    {"eval", pony::cli::eval_main, "score a trained model against a dataset's ground truth (metrics.json)"},
    {"synth", pony::cli::synth_main, "render a synthetic video dataset (procedural or 0 A.D. animals) with ground truth"},
};

void usage() {
  std::printf("usage: pony <command> [options]   (pony <command> --help for its options)\n\ncommands:\n");
  for (const auto& c : kCommands) std::printf("  %-10s %s\n", c.name, c.help);
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 2 || std::string(argv[1]) == "--help" || std::string(argv[1]) == "-h") {
    usage();
    return argc < 2 ? 2 : 0;
  }
  const std::string cmd = argv[1];
  std::vector<std::string> args(argv + 2, argv + argc);
  for (const auto& c : kCommands) {
    if (cmd != c.name) continue;
    try {
      return c.main(args);
    } catch (const pony::Error& e) {
      std::fprintf(stderr, "pony %s: error: %s\n", c.name, e.what());
      return 2;
    } catch (const std::exception& e) {
      std::fprintf(stderr, "pony %s: internal error: %s\n", c.name, e.what());
      return 1;
    }
  }
  std::fprintf(stderr, "pony: unknown command '%s'\n", cmd.c_str());
  usage();
  return 2;
}
