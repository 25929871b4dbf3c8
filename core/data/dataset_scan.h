// dataset_scan.h: finds the sequences and frames of one split of a dataset (DATA.md layout),
// validates every frame, and returns an index the clip loader reads from.
//
// A frame is one `<id>_rgb.png|jpg|jpeg` with its `<id>_mask.png`, and optionally `<id>_box.txt`,
// `<id>_feat16.png` and `<id>_gt.json` beside it. Sequences are sorted by directory name and frames
// by file name (ids are zero-padded, so this is frame order, as the reference loader does).
//
// Validation is cheap on purpose: RGB and feat16 images are checked from their headers only (PNG
// IHDR, JPEG SOF), masks are decoded (the "not empty" check needs the pixels), boxes and ground
// truth are parsed; frames are checked by a few threads. A file whose header is fine but whose
// body is corrupt therefore passes the scan and is reported when the loader reads it (as a
// pony::Error from ClipLoader::next naming the file), unless ScanOptions::full_decode is set.
#pragma once
#include <cstddef>
#include <filesystem>
#include <functional>
#include <string>
#include <vector>

namespace pony::data {

// The files of one frame; optional files that do not exist are empty paths.
struct FrameFiles {
  std::string id;               // the `<id>` prefix, e.g. "000012"
  std::filesystem::path rgb;    // always set
  std::filesystem::path mask;   // always set
  std::filesystem::path box;    // empty: no box file (the crop covered a default frame, see frame_tensors.h)
  std::filesystem::path feat;   // empty: no feat16 file (only when ScanOptions::features_optional)
  std::filesystem::path gt;     // empty: no ground truth (real data)
};

// A run of consecutive valid frames of one sequence directory. Without skip_bad every sequence
// is one part (part 0); with skip_bad a bad frame splits its directory into parts 0, 1, ...
struct Sequence {
  std::string name;  // the directory name
  int part = 0;
  std::filesystem::path dir;
  std::vector<FrameFiles> frames;  // at least 2
};

// One thing wrong with one file.
struct ScanProblem {
  std::filesystem::path file;
  std::string what;
};

struct ScanOptions {
  bool features_optional = false;  // a missing _feat16.png is a problem unless this is set
  bool skip_bad = false;           // false: throw one pony::Error listing every problem
  bool full_decode = false;        // also decode RGB and feat16 fully (slower; catches corrupt bodies)
  int threads = 4;                 // frames are validated in parallel
  // Receives each warning (short sequences skipped, ...); when empty, warnings go to std::cerr.
  std::function<void(const std::string&)> on_warning;
};

struct DatasetIndex {
  std::filesystem::path root;
  std::string split;
  // From dataset.json when present; otherwise image_size is the first frame's RGB width and the
  // strings are empty.
  bool has_info = false;
  int image_size = 0;
  std::string species, source, feature;
  double fps = 0;
  std::vector<Sequence> sequences;     // sorted by (name, part)
  std::vector<ScanProblem> problems;   // only non-empty with skip_bad (else scan_dataset throws)
  std::vector<std::string> warnings;
  bool all_have_features = true;       // every frame has a _feat16.png

  size_t num_frames() const;
};

// Scans root/split ("train" or "test"). Throws pony::Error when root/split is not a directory,
// when (without skip_bad) any problem is found, listing them all (at most ~20 lines, then
// "and N more"), or when no sequence with at least 2 frames remains.
DatasetIndex scan_dataset(const std::filesystem::path& root, const std::string& split,
                          const ScanOptions& options = {});

// "file: what" lines, at most max_lines of them, then "... and N more problems".
std::string format_problems(const std::vector<ScanProblem>& problems, size_t max_lines = 20);

// Image dimensions from the file header (PNG IHDR or JPEG SOF) without decoding the pixels.
// channels is 1 (grey), 2 (grey+alpha), 3 (RGB) or 4 (RGBA); depth is bits per channel.
struct ImageHeader {
  int width = 0, height = 0, channels = 0, depth = 0;
};
// Throws pony::Error naming the file when it is missing, not a PNG/JPEG, or truncated.
ImageHeader read_image_header(const std::filesystem::path& path);

}  // namespace pony::data
