// synth.h: `pony synth` as a library call: writes a synthetic video dataset (DATA.md layout) of
// procedural or 0 A.D. animals with ground truth, deterministically from a seed.
//
// Per sequence: a scene (scene.h) drawn from a generator seeded by (seed, split, index); pass 1
// poses every frame and projects it with the full-frame camera (full_width x full_height) to get
// the raw boxes, smoothed into square crops (crop_tracker.h); pass 2 renders each frame with the
// crop camera (pinhole.h: the full camera re-pointed at the crop centre, fov spanning the crop;
// _box.txt records that crop in full-frame pixels, approximately the full frame's crop) and
// writes it. Frames of all sequences render in parallel in the thread pool; each frame is a pure
// function of its inputs, so the bytes do not depend on the thread count. dataset.json is
// written last, after every frame is in place. Nothing is written before pass 1 has succeeded
// for every sequence (clips, backdrops and crops), so a bad clip or image leaves no output.
//
// Per sequence, dataset.json also records the texture variant drawn for the asset (0 A.D.), the
// root speed in body lengths per second and where its ground speed came from (asset_source.h).
#pragma once
#include <cstdint>
#include <filesystem>
#include <map>
#include <string>
#include <vector>

#include "core/data/progress.h"
#include "core/synth/scene.h"

namespace pony::data {

struct SynthOptions {
  std::string source = "procedural";  // procedural | 0ad
  std::string species;                // default: quadruped (procedural), horse (0ad)
  std::vector<std::string> assets, test_assets;  // asset_source.h specs; empty = defaults
  int sequences = 8, test_sequences = 2, frames = 16, size = 256;
  double fps = 10;
  uint64_t seed = 0;
  std::string camera = "mixed";  // orbit | follow | static | mixed
  Range distance{2.2, 3.5}, elevation_deg{3, 30}, fov_deg{20, 40}, light{0.35, 0.65};
  std::string background = "mixed";  // solid | noise | mixed (solid or noise) | a directory of images
  std::filesystem::path backgrounds;  // with "mixed": adds these images (solid, noise, image equally likely)
  std::vector<std::string> clips;     // empty = default_clips(source)
  double still_weight = 1.0 / 3;      // weight of an idle/graze clip against 1 for a locomotion clip
  int spp = 3;                       // supersampling per axis of RGB and mask
  int full_width = 1280, full_height = 720;
  std::filesystem::path out;
  bool overwrite = false;             // replace train/, test/ and dataset.json of an existing dataset
  std::filesystem::path zeroad_cache;  // empty = zeroad_cache_dir()
  Progress::Mode progress = Progress::Mode::kAuto;
};

// Options from "--name value" pairs (names without the dashes, as `pony synth --help` lists
// them); throws pony::Error naming the option for an unknown name or a malformed value.
SynthOptions synth_options_from_strings(const std::map<std::string, std::string>& values);
// Throws pony::Error naming the option when a value is out of range.
void validate_synth_options(const SynthOptions& options);
// The option names synth_options_from_strings accepts, and its flags (no value).
const std::vector<std::string>& synth_option_names();
const std::vector<std::string>& synth_flag_names();

struct SynthSummary {
  int train_sequences = 0, test_sequences = 0;
  int64_t frames = 0;
  double seconds = 0;  // pass 1 + pass 2 wall time
};

SynthSummary run_synth(const SynthOptions& options);

}  // namespace pony::data
