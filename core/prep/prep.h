// prep.h: `pony prep` as a library call: one real video plus its per-frame instance masks ->
// dataset sequences in the layout of DATA.md, following REFERENCE 1.1's preprocessing:
//
//   1. read every frame and its masks (mask_reader.h); record each instance's box, overlap with
//      other instances (tracks.h) and motion (median DIS flow magnitude inside its mask between
//      this frame and the previous one, or the next one for frame 0; motion_filter.h);
//   2. drop overlapped and low-motion frames; what remains of a track in a row is a segment;
//      segments shorter than min_length are dropped;
//   3. smooth each segment's square boxes over time (box_smoother.h);
//   4. read the video again and write each kept frame's square crop (crop.h), resized to
//      size x size: <id>_rgb.png, <id>_mask.png, <id>_box.txt, with <id> the zero-padded video
//      frame index, into <out>/<split>/<name>_<instance>_<segment>/ (segment 000, 001, ...).
//
// With ViT weights (--weights), <id>_feat16.png holds the PCA-16 of the ViT keys fitted on the
// foreground patches of every crop of the run (core/features/vit_features.h; dataset.json says
// feature "dino-pca16"); without, no _feat16.png is written (feature "none"). All input checks happen in step 1, before anything is written; the sequences
// are written under <out>/.prep-<name>-<split>.tmp/ and renamed into place only when all are
// complete, and dataset.json is written atomically last, so a failure leaves no partial
// sequence behind. Sequence folders of the same name from an earlier run are replaced.
#pragma once
#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "core/data/progress.h"
#include "core/prep/tracks.h"

namespace pony::data {

struct PrepOptions {
  std::filesystem::path video, masks, out;
  std::string split = "train";  // train | test
  std::string name;             // sequence prefix; empty: the video's file stem
  std::string species;          // for dataset.json; may stay empty
  int size = 256;               // crop side after resizing
  double min_motion = 0.5;      // px per frame (full-frame pixels); 0 keeps every frame
  int smooth = 5;               // box smoothing window, frames (1: none)
  int min_length = 10;          // shortest segment written, frames
  double margin = 0.1;          // crop margin, fraction of the box side on each side
  std::filesystem::path weights;  // ViT weights (safetensors, timm names) for _feat16.png; empty: none
  OverlapRule overlap;
  int flow_max_side = 640;      // flow resolution cap, see motion_filter.h
  Progress::Mode progress = Progress::Mode::kAuto;
};

struct SequenceSummary {
  std::string name;
  int64_t first_frame = 0, frames = 0;
};

struct InstanceSummary {
  int id = 0;  // as named in the sequence folders
  TrackPlan plan;
  std::vector<SequenceSummary> sequences;
};

struct PrepSummary {
  int64_t frames = 0;
  double fps = 0;
  int width = 0, height = 0;
  std::string mask_layout;
  std::vector<InstanceSummary> instances;
  std::filesystem::path split_dir;
  int64_t frames_written = 0;
  int64_t feature_patches = 0;  // foreground patches the feature PCA was fitted on (0: no features)
};

// Throws pony::Error naming the file for bad input (missing or unreadable video or masks, mask
// count != frame count, mask size != frame size, corrupt masks, bad options, --weights).
PrepSummary run_prep(const PrepOptions& options);

// The summary lines: frames read; per instance kept, dropped for overlap, for low motion, in too
// short segments, and the segments written; the feature and sharpness notes.
std::string format_summary(const PrepSummary& summary);

}  // namespace pony::data
