// synth_command.cpp: `pony synth`: writes a synthetic video dataset (core/synth/synth.h).
#include <cstdio>

#include "autodiff/error.h"
#include "autodiff/thread_pool.h"
#include "cli.h"
#include "core/data/dataset_format.h"
#include "core/synth/contact_sheet.h"
#include "core/synth/synth.h"

namespace pony::cli {

namespace {

void print_help() {
  std::printf(
      "usage: pony synth --out DIR [options]\n"
      "Renders a synthetic video dataset in DATA.md's layout (train/ and test/ sequences of\n"
      "_rgb.png, _mask.png, _box.txt, _feat16.png, _gt.json, and dataset.json), deterministic in --seed.\n"
      "The animal moves at its clip's ground speed (planted paws do not slide); 0 A.D. sequences each\n"
      "draw one of the asset's texture variants; dataset.json records both per sequence.\n"
      "\n"
      "  --source procedural|0ad   asset source (default procedural)\n"
      "  --species S               recorded species; 0ad: which animals (default quadruped / horse)\n"
      "  --assets A,B,..           procedural: a count N (seeds 1..N) or seeds / procedural_<seed>;\n"
      "                            0ad: asset names (default every asset of the species but the test ones)\n"
      "  --test-assets C,..        held-out animals of the test split (procedural default 2 new seeds;\n"
      "                            0ad default the species' last asset)\n"
      "  --sequences N             training sequences (default 8)\n"
      "  --test-sequences M        test sequences (default 2)\n"
      "  --frames F                frames per sequence (default 16)\n"
      "  --size S                  crop size in pixels (default 256)\n"
      "  --fps R                   frame rate (default 10)\n"
      "  --seed K                  seed of everything random (default 0)\n"
      "  --camera orbit|follow|static|mixed   camera motion (default mixed)\n"
      "  --distance lo,hi          camera distance in body lengths (default 2.2,3.5)\n"
      "  --elevation lo,hi         camera elevation in degrees (default 3,30)\n"
      "  --fov lo,hi               vertical fov of the full-frame camera in degrees (default 20,40)\n"
      "  --background solid|noise|mixed|DIR   backdrop; DIR = a folder of .png/.jpg (default mixed)\n"
      "  --backgrounds DIR         with --background mixed: also photos from DIR (.png/.jpg), so that\n"
      "                            solid, noise and photo backdrops are equally likely\n"
      "  --light lo,hi             ambient light range; diffuse = (1.05 - ambient) * U(0.85, 1.15)\n"
      "                            (default 0.35,0.65)\n"
      "  --clips walk,trot,..      gaits to play (default: procedural all gaits; 0ad walk,trot,gallop,idle)\n"
      "  --still-weight W          an idle or graze clip is drawn W times as often as a walk, trot,\n"
      "                            canter or gallop clip (default 0.333: a third as likely)\n"
      "  --spp N                   supersampling per axis of RGB and mask (default 3)\n"
      "  --full-size W,H           full-frame camera resolution (default 1280,720)\n"
      "  --zeroad-cache DIR        0 A.D. cache (default $PONY_CACHE/0ad or ~/.cache/ponymation/0ad)\n"
      "  --out DIR                 output directory (must be empty unless --overwrite)\n"
      "  --overwrite               replace the dataset in a non-empty DIR\n"
      "  --quiet                   no progress output\n"
      "  --contact-sheet FILE.png  also write an overview PNG: rows of sequences, each with RGB,\n"
      "                            mask and the first feature channels of a few frames\n");
}

}  // namespace

int synth_main(const std::vector<std::string>& argv) {
  if (help_requested(argv)) {
    print_help();
    return 0;
  }
  const auto& names = pony::data::synth_option_names();
  const auto& flags = pony::data::synth_flag_names();
  std::vector<std::string> options_and_sheet = names;
  options_and_sheet.push_back("contact-sheet");
  Args args(argv, flags, options_and_sheet, "synth");
  args.reject_positional();
  std::map<std::string, std::string> values;
  for (const auto& n : names)
    if (auto v = args.get(n)) values[n] = *v;
  for (const auto& f : flags)
    if (args.has(f)) values[f] = "1";
  const pony::data::SynthOptions options = pony::data::synth_options_from_strings(values);
  const pony::data::SynthSummary s = pony::data::run_synth(options);
  std::printf("pony synth: %d train + %d test sequences, %lld frames in %.1f s (%.1f frames/s, %d threads) -> %s\n",
              s.train_sequences, s.test_sequences, static_cast<long long>(s.frames), s.seconds,
              s.seconds > 0 ? double(s.frames) / s.seconds : 0.0, ThreadPool::global().size(),
              options.out.string().c_str());
  if (auto sheet = args.get("contact-sheet")) {
    pony::data::write_image_atomic(*sheet, pony::data::make_contact_sheet(options.out));
    std::printf("pony synth: contact sheet -> %s\n", sheet->c_str());
  }
  return 0;
}

}  // namespace pony::cli
