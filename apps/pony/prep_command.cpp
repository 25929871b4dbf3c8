// prep_command.cpp: `pony prep`: a real video plus per-frame instance masks -> dataset sequences
// (core/prep/prep.h does the work; this parses the options and prints the summary).
#include <cstdio>
#include <string>
#include <vector>

#include "autodiff/error.h"
#include "cli.h"
#include "core/prep/prep.h"

namespace pony::cli {

namespace {

void print_help() {
  std::printf(
      "usage: pony prep --video V --masks DIR --out DATASET [--split train|test] [--name PREFIX]\n"
      "                 [--size 256] [--min-motion PX] [--smooth FRAMES] [--min-length N]\n"
      "                 [--margin FRAC] [--species NAME] [--weights W] [--quiet]\n"
      "Turns a video and its per-frame instance masks into dataset sequences (DATA.md layout):\n"
      "DATASET/<split>/<PREFIX>_<instance>_<segment>/<frame>_rgb.png, _mask.png, _box.txt, and\n"
      "DATASET/dataset.json (source \"video\", fps of the video, feature \"none\").\n"
      "  --video V         any video OpenCV (FFmpeg) decodes\n"
      "  --masks DIR       PNG masks, one of two layouts (detected from the names):\n"
      "                    label: one PNG per frame, the i-th file in natural order is frame i;\n"
      "                      values are instance ids (0 background, 1..254; 16-bit for more);\n"
      "                      an 8-bit mask whose maximum is 255 is one instance (pixels > 127)\n"
      "                    per-instance: every file named <frame>_<instance>.png (decimal);\n"
      "                      pixels > 127 are the instance; frame numbers count from the smallest\n"
      "                    ids must name the same animal in every frame (one track per id)\n"
      "  --out DATASET     dataset folder (created; same-named sequences are replaced)\n"
      "  --split S         train (default) or test\n"
      "  --name PREFIX     sequence name prefix (default: the video's file name stem)\n"
      "  --size N          crop side in pixels after resizing (default 256)\n"
      "  --min-motion PX   drop frames whose median DIS optical-flow magnitude inside the mask\n"
      "                    (greyscale full frames, in full-frame pixels per frame) is below PX\n"
      "                    (default 0.5; 0 keeps all)\n"
      "  --smooth FRAMES   Gaussian box smoothing over about FRAMES frames (sigma FRAMES/4),\n"
      "                    within each segment (default 5; 1 = none)\n"
      "  --min-length N    drop segments shorter than N frames (default 10)\n"
      "  --margin FRAC     square crop = box side * (1 + 2 FRAC), centred (default 0.1)\n"
      "  --species NAME    written to dataset.json\n"
      "  --weights W       DINO ViT weights (safetensors, timm names): writes <id>_feat16.png, the\n"
      "                    PCA-16 of the last block's keys fitted on the crops' foreground patches\n"
      "  --quiet           no progress lines\n"
      "Frames where another instance's mask reaches into the instance's box (grown by 10 %%) are\n"
      "dropped; a dropped frame ends a segment. Crops past the frame border are zero-padded and\n"
      "_box.txt keeps the true crop: frame_id x0 y0 w h full_w full_h sharpness, where sharpness\n"
      "is the variance of the Laplacian of the grey crop. Without --weights no _feat16.png is written.\n");
}

}  // namespace

int prep_main(const std::vector<std::string>& argv) {
  if (help_requested(argv)) {
    print_help();
    return 0;
  }
  Args args(argv, {"quiet"},
            {"video", "masks", "out", "split", "name", "size", "min-motion", "smooth", "min-length", "margin", "species",
             "weights"},
            "prep");
  args.reject_positional();
  const auto video = args.get("video"), masks = args.get("masks"), out = args.get("out");
  PONY_CHECK(video && masks && out, "pony prep: --video, --masks and --out are required (see pony prep --help)");
  data::PrepOptions o;
  o.video = *video;
  o.masks = *masks;
  o.out = *out;
  o.split = args.get("split").value_or("train");
  o.name = args.get("name").value_or("");
  o.species = args.get("species").value_or("");
  o.weights = args.get("weights").value_or("");
  o.size = args.get_int("size", o.size);
  o.min_motion = args.get_double("min-motion", o.min_motion);
  o.smooth = args.get_int("smooth", o.smooth);
  o.min_length = args.get_int("min-length", o.min_length);
  o.margin = args.get_double("margin", o.margin);
  if (args.has("quiet")) o.progress = data::Progress::Mode::kQuiet;
  const data::PrepSummary summary = data::run_prep(o);
  std::printf("%s", data::format_summary(summary).c_str());
  return 0;
}

}  // namespace pony::cli
