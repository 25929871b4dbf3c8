// dataset_scan.cpp: listing and validating one split of a dataset (see dataset_scan.h).
#include "core/data/dataset_scan.h"

#include <algorithm>
#include <atomic>
#include <fstream>
#include <iostream>
#include <map>
#include <set>
#include <sstream>
#include <thread>

#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>

#include "autodiff/error.h"
#include "core/config/json_integer.h"
#include "core/data/dataset_format.h"
#include "core/data/frame_tensors.h"

namespace pony::data {

namespace fs = std::filesystem;

size_t DatasetIndex::num_frames() const {
  size_t n = 0;
  for (const auto& s : sequences) n += s.frames.size();
  return n;
}

std::string format_problems(const std::vector<ScanProblem>& problems, size_t max_lines) {
  std::ostringstream s;
  const size_t shown = std::min(problems.size(), max_lines);
  for (size_t i = 0; i < shown; ++i) s << "  " << problems[i].file.string() << ": " << problems[i].what << "\n";
  if (problems.size() > shown) s << "  ... and " << problems.size() - shown << " more problems\n";
  return s.str();
}

namespace {

uint32_t big_endian(const unsigned char* p, int bytes) {
  uint32_t v = 0;
  for (int i = 0; i < bytes; ++i) v = (v << 8) | p[i];
  return v;
}

ImageHeader png_header(std::ifstream& in, const fs::path& path) {
  unsigned char h[26];  // signature, IHDR length and tag, width, height, depth, colour type
  in.seekg(0);
  in.read(reinterpret_cast<char*>(h), 26);
  PONY_CHECK(in.gcount() == 26 && std::string(reinterpret_cast<char*>(h + 12), 4) == "IHDR", "image ", path.string(),
             ": truncated PNG header (no IHDR chunk)");
  ImageHeader r;
  r.width = int(big_endian(h + 16, 4));
  r.height = int(big_endian(h + 20, 4));
  r.depth = h[24];
  switch (h[25]) {
    case 0: r.channels = 1; break;
    case 2: case 3: r.channels = 3; break;
    case 4: r.channels = 2; break;
    case 6: r.channels = 4; break;
    default: throw_error("image ", path.string(), ": PNG colour type ", int(h[25]), " is not valid");
  }
  PONY_CHECK(r.width > 0 && r.height > 0, "image ", path.string(), ": PNG header gives size 0");
  PONY_CHECK(r.depth == 1 || r.depth == 2 || r.depth == 4 || r.depth == 8 || r.depth == 16, "image ", path.string(),
             ": PNG bit depth ", r.depth, " is not valid");
  return r;
}

ImageHeader jpeg_header(std::ifstream& in, const fs::path& path) {
  in.seekg(2);
  for (;;) {
    int c = in.get();
    PONY_CHECK(c != EOF, "image ", path.string(), ": JPEG ends before its frame header (SOF)");
    if (c != 0xFF) continue;
    int marker;
    do marker = in.get();
    while (marker == 0xFF);
    PONY_CHECK(marker != EOF, "image ", path.string(), ": JPEG ends before its frame header (SOF)");
    if (marker == 0x01 || marker == 0xD8 || (marker >= 0xD0 && marker <= 0xD7) || marker == 0x00) continue;
    PONY_CHECK(marker != 0xD9 && marker != 0xDA, "image ", path.string(), ": JPEG has no frame header (SOF)");
    unsigned char len_bytes[2];
    in.read(reinterpret_cast<char*>(len_bytes), 2);
    PONY_CHECK(in.gcount() == 2, "image ", path.string(), ": truncated JPEG segment");
    const int length = int(big_endian(len_bytes, 2));
    PONY_CHECK(length >= 2, "image ", path.string(), ": malformed JPEG segment length");
    const bool sof = marker >= 0xC0 && marker <= 0xCF && marker != 0xC4 && marker != 0xC8 && marker != 0xCC;
    if (sof) {
      unsigned char f[6];
      in.read(reinterpret_cast<char*>(f), 6);
      PONY_CHECK(in.gcount() == 6, "image ", path.string(), ": truncated JPEG frame header");
      ImageHeader r;
      r.depth = f[0];
      r.height = int(big_endian(f + 1, 2));
      r.width = int(big_endian(f + 3, 2));
      r.channels = f[5];
      PONY_CHECK(r.width > 0 && r.height > 0, "image ", path.string(), ": JPEG frame header gives size 0");
      PONY_CHECK(r.channels >= 1 && r.channels <= 4 && r.depth >= 2 && r.depth <= 16, "image ", path.string(),
                 ": JPEG frame header gives ", r.channels, " components of ", r.depth, " bits (expected 1..4, 2..16)");
      return r;
    }
    in.seekg(length - 2, std::ios::cur);
  }
}

}  // namespace

ImageHeader read_image_header(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  PONY_CHECK(in.good(), "image ", path.string(), " cannot be opened");
  unsigned char sig[8] = {};
  in.read(reinterpret_cast<char*>(sig), 8);
  const auto got = in.gcount();
  static const unsigned char png_sig[8] = {0x89, 'P', 'N', 'G', 0x0D, 0x0A, 0x1A, 0x0A};
  if (got == 8 && std::equal(sig, sig + 8, png_sig)) return png_header(in, path);
  if (got >= 3 && sig[0] == 0xFF && sig[1] == 0xD8 && sig[2] == 0xFF) return jpeg_header(in, path);
  throw_error("image ", path.string(), " is neither a PNG nor a JPEG (corrupt or not an image)");
}

namespace {

// One frame found on disk, before validation.
struct Candidate {
  FrameFiles files;
  std::vector<ScanProblem> problems;
};

void check_frame(Candidate& c, const ScanOptions& options, int expected_size) {
  auto problem = [&](const fs::path& file, const std::string& what) { c.problems.push_back({file, what}); };
  auto guarded = [&](const fs::path& file, auto&& body) {
    try {
      body();
    } catch (const std::exception& e) {
      problem(file, e.what());
    }
  };
  const FrameFiles& f = c.files;
  if (f.rgb.empty()) return;  // already reported as missing
  int rgb_w = 0, rgb_h = 0;
  guarded(f.rgb, [&] {
    if (options.full_decode) {
      const cv::Mat rgb = read_image_rgb(f.rgb);
      rgb_w = rgb.cols, rgb_h = rgb.rows;
    } else {
      const ImageHeader h = read_image_header(f.rgb);
      rgb_w = h.width, rgb_h = h.height;
    }
    if (rgb_w != rgb_h) {
      problem(f.rgb, "RGB crop is " + std::to_string(rgb_w) + "x" + std::to_string(rgb_h) +
                         ", expected a square image");
      rgb_w = rgb_h = 0;  // the mask is then not compared with it
    } else if (expected_size > 0 && rgb_w != expected_size)
      problem(f.rgb, "RGB crop is " + std::to_string(rgb_w) + " pixels wide, dataset.json says image_size " +
                         std::to_string(expected_size));
  });
  if (!fs::exists(f.mask)) {
    problem(f.mask, "mask is missing");
  } else {
    guarded(f.mask, [&] {
      const cv::Mat mask = read_mask_channel(f.mask);
      if (rgb_w > 0 && (mask.cols != rgb_w || mask.rows != rgb_h)) {
        problem(f.mask, "mask is " + std::to_string(mask.cols) + "x" + std::to_string(mask.rows) + ", RGB is " +
                            std::to_string(rgb_w) + "x" + std::to_string(rgb_h));
      }
      double max_value = 0;
      cv::minMaxLoc(mask, nullptr, &max_value);
      if (max_value <= kMaskForegroundByte) {
        problem(f.mask, "mask is empty (no pixel above " + std::to_string(kMaskForegroundByte) + ")");
      }
    });
  }
  if (!f.box.empty()) guarded(f.box, [&] { check_box(read_box(f.box), f.box); });
  if (f.feat.empty()) {
    if (!options.features_optional) {
      fs::path expected = f.rgb.parent_path() / (f.id + "_feat16.png");
      problem(expected, "feat16 features are missing (set features optional to allow this)");
    }
  } else {
    guarded(f.feat, [&] {
      int w = 0, h = 0, channels = 0, depth = 8;
      if (options.full_decode) {
        const cv::Mat tiles = read_image_rgb(f.feat);
        w = tiles.cols, h = tiles.rows, channels = 3;
      } else {
        const ImageHeader hd = read_image_header(f.feat);
        w = hd.width, h = hd.height, channels = hd.channels, depth = hd.depth;
      }
      if (depth != 8 || channels < 3) {
        problem(f.feat, "feat16 image must be 8-bit RGB, got " + std::to_string(channels) + " channels of " +
                            std::to_string(depth) + " bits");
      } else if (w % 6 != 0 || w != 6 * h) {
        problem(f.feat, "feat16 image is " + std::to_string(w) + "x" + std::to_string(h) +
                            ", expected 6 square tiles side by side (width = 6 x height)");
      }
    });
  }
  if (!f.gt.empty()) guarded(f.gt, [&] { (void)read_ground_truth(f.gt); });
}

void read_info(const fs::path& path, DatasetIndex& index, std::vector<ScanProblem>& problems) {
  std::ifstream in(path);
  if (!in.good()) {
    problems.push_back({path, "cannot be read"});
    return;
  }
  std::string field;
  try {
    const nlohmann::json j = nlohmann::json::parse(in);
    PONY_CHECK(j.is_object(), "expected a JSON object");
    // Unknown keys are fine here: writers add licence, attribution and asset lists.
    field = "image_size";
    if (j.contains(field)) index.image_size = require_json_integer<int>(j.at(field), "field '" + field + "'");
    PONY_CHECK(index.image_size >= 0, "field image_size must be positive");
    field = "species";
    if (j.contains(field)) index.species = j.at(field).get<std::string>();
    field = "source";
    if (j.contains(field)) index.source = j.at(field).get<std::string>();
    field = "feature";
    if (j.contains(field)) index.feature = j.at(field).get<std::string>();
    field = "fps";
    if (j.contains(field)) index.fps = j.at(field).get<double>();
    index.has_info = true;
  } catch (const nlohmann::json::exception& e) {
    problems.push_back({path, field.empty() ? std::string("is not valid JSON: ") + e.what()
                                            : "field '" + field + "' is malformed (" + e.what() + ")"});
    index.image_size = 0;
  } catch (const Error& e) {
    problems.push_back({path, e.what()});
    index.image_size = 0;
  }
}

bool ends_with(const std::string& s, const std::string& suffix) {
  return s.size() >= suffix.size() && s.compare(s.size() - suffix.size(), suffix.size(), suffix) == 0;
}

}  // namespace

DatasetIndex scan_dataset(const fs::path& root, const std::string& split, const ScanOptions& options) {
  const fs::path split_dir = root / split;
  PONY_CHECK(fs::is_directory(split_dir), "dataset split ", split_dir.string(), " is not a directory");
  DatasetIndex index;
  index.root = root;
  index.split = split;
  std::vector<ScanProblem> problems;
  auto warn = [&](const std::string& message) {
    index.warnings.push_back(message);
    if (options.on_warning) options.on_warning(message);
    else std::cerr << "warning: " << message << "\n";
  };
  if (fs::exists(root / "dataset.json")) read_info(root / "dataset.json", index, problems);

  std::vector<fs::path> dirs;
  for (const auto& entry : fs::directory_iterator(split_dir)) {
    if (entry.is_directory()) dirs.push_back(entry.path());
  }
  std::sort(dirs.begin(), dirs.end());

  // Find the frames of each directory; validation happens below, in parallel over all frames.
  std::vector<std::pair<fs::path, std::vector<Candidate>>> found;
  for (const auto& dir : dirs) {
    std::set<std::string> names;
    for (const auto& entry : fs::directory_iterator(dir)) {
      if (entry.is_regular_file()) names.insert(entry.path().filename().string());
    }
    std::map<std::string, Candidate> by_id;
    // A mask without any RGB file is a frame whose RGB is missing.
    for (const auto& name : names) {
      if (!ends_with(name, "_mask.png")) continue;
      const std::string id = name.substr(0, name.size() - 9);
      if (names.count(id + "_rgb.png") || names.count(id + "_rgb.jpg") || names.count(id + "_rgb.jpeg")) continue;
      Candidate& c = by_id[id];
      c.files.id = id;
      c.files.mask = dir / name;
      c.problems.push_back({dir / (id + "_rgb.png"), "RGB crop is missing (no " + id + "_rgb.png or .jpg beside " +
                                                          name + ")"});
    }
    for (const auto& name : names) {
      std::string id;
      for (const char* suffix : {"_rgb.png", "_rgb.jpg", "_rgb.jpeg"}) {
        if (ends_with(name, suffix)) id = name.substr(0, name.size() - std::string(suffix).size());
      }
      if (id.empty()) continue;
      auto [it, inserted] = by_id.try_emplace(id);
      Candidate& c = it->second;
      if (!inserted) {
        c.problems.push_back({dir / name, "a second RGB file for frame " + id + " (besides " +
                                              c.files.rgb.filename().string() + ")"});
        continue;
      }
      c.files.id = id;
      c.files.rgb = dir / name;
      c.files.mask = dir / (id + "_mask.png");
      if (names.count(id + "_box.txt")) c.files.box = dir / (id + "_box.txt");
      if (names.count(id + "_feat16.png")) c.files.feat = dir / (id + "_feat16.png");
      if (names.count(id + "_gt.json")) c.files.gt = dir / (id + "_gt.json");
    }
    if (by_id.size() < 2) {
      warn("sequence " + dir.string() + " has " + std::to_string(by_id.size()) +
           " frame(s), fewer than 2; skipped");
      continue;
    }
    std::vector<Candidate> frames;
    for (auto& [id, c] : by_id) frames.push_back(std::move(c));  // std::map keeps ids sorted
    found.emplace_back(dir, std::move(frames));
  }

  std::vector<Candidate*> jobs;
  for (auto& [dir, frames] : found) {
    for (auto& c : frames) jobs.push_back(&c);
  }
  const int expected_size = index.has_info ? index.image_size : 0;
  std::atomic<size_t> next{0};
  auto work = [&] {
    for (size_t i; (i = next.fetch_add(1)) < jobs.size();) check_frame(*jobs[i], options, expected_size);
  };
  const int threads = std::max(1, std::min<int>(options.threads, int(jobs.size())));
  std::vector<std::thread> pool;
  for (int t = 1; t < threads; ++t) pool.emplace_back(work);
  work();
  for (auto& t : pool) t.join();

  for (auto& [dir, frames] : found) {
    for (auto& c : frames) problems.insert(problems.end(), c.problems.begin(), c.problems.end());
  }
  if (!problems.empty() && !options.skip_bad) {
    throw Error("dataset " + split_dir.string() + ": " + std::to_string(problems.size()) + " problem(s):\n" +
                format_problems(problems));
  }

  // Good frames in runs; with skip_bad a bad frame ends a run, so a part never bridges a gap.
  for (auto& [dir, frames] : found) {
    std::vector<std::vector<FrameFiles>> runs(1);
    for (auto& c : frames) {
      if (c.problems.empty()) runs.back().push_back(c.files);
      else if (!runs.back().empty()) runs.emplace_back();
    }
    int part = 0;
    for (auto& run : runs) {
      if (run.empty()) continue;
      if (run.size() < 2) {
        warn("sequence " + dir.string() + ": a run of " + std::to_string(run.size()) +
             " good frame(s) between bad ones is shorter than 2; dropped");
        continue;
      }
      for (const auto& f : run) index.all_have_features = index.all_have_features && !f.feat.empty();
      index.sequences.push_back({dir.filename().string(), part++, dir, std::move(run)});
    }
  }
  index.problems = std::move(problems);
  PONY_CHECK(!index.sequences.empty(), "dataset split ", split_dir.string(),
             " has no sequence with at least 2 valid frames",
             index.problems.empty() ? std::string() : ":\n" + format_problems(index.problems));
  if (index.image_size <= 0) {
    try {
      index.image_size = read_image_header(index.sequences.front().frames.front().rgb).width;
    } catch (const Error&) {
      index.image_size = read_image_rgb(index.sequences.front().frames.front().rgb).cols;
    }
  }
  return index;
}

}  // namespace pony::data
