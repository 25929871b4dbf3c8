// prep.cpp: the two-pass driver of prep.h (pass 1 measures and checks, pass 2 writes).
#include "core/prep/prep.h"

#include <cmath>
#include <cstdio>
#include <fstream>
#include <map>
#include <sstream>

#include <nlohmann/json.hpp>
#include <opencv2/imgproc.hpp>

#include "autodiff/error.h"
#include "core/config/json_integer.h"
#include "core/data/dataset_format.h"
#include "core/features/vit_features.h"
#include "core/prep/crop.h"
#include "core/prep/mask_reader.h"
#include "core/prep/motion_filter.h"
#include "core/prep/video_reader.h"

namespace pony::data {

namespace {

void check_options(const PrepOptions& o) {
  PONY_CHECK(o.weights.empty() || std::filesystem::is_regular_file(o.weights), "prep: --weights ",
             o.weights.string(), " does not exist");
  PONY_CHECK(!o.video.empty(), "prep: no video given (--video)");
  PONY_CHECK(!o.masks.empty(), "prep: no mask folder given (--masks)");
  PONY_CHECK(!o.out.empty(), "prep: no output dataset folder given (--out)");
  PONY_CHECK(o.split == "train" || o.split == "test", "prep: --split must be train or test, got '", o.split, "'");
  PONY_CHECK(o.size >= 8 && o.size <= 4096, "prep: --size must be in [8, 4096], got ", o.size);
  PONY_CHECK(std::isfinite(o.min_motion) && o.min_motion >= 0, "prep: --min-motion must be >= 0 pixels, got ",
             o.min_motion);
  PONY_CHECK(o.smooth >= 1, "prep: --smooth must be >= 1 frame, got ", o.smooth);
  PONY_CHECK(o.min_length >= 1, "prep: --min-length must be >= 1 frame, got ", o.min_length);
  PONY_CHECK(std::isfinite(o.margin) && o.margin >= 0 && o.margin <= 2, "prep: --margin must be in [0, 2], got ",
             o.margin);
}

std::string sequence_prefix(const PrepOptions& o) {
  std::string name = o.name.empty() ? o.video.stem().string() : o.name;
  PONY_CHECK(!name.empty() && name[0] != '.' && name.find('/') == std::string::npos &&
                 name.find('\\') == std::string::npos,
             "prep: sequence prefix '", name, "' (--name) must be a plain folder name");
  return name;
}

// An existing dataset.json must describe the same kind of data; prep will not relabel a synthetic
// dataset or mix crop sizes.
void check_existing_info(const std::filesystem::path& info_path, int size) {
  if (!std::filesystem::exists(info_path)) return;
  std::ifstream in(info_path);
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(in);
  } catch (const std::exception& e) {
    throw_error("prep: ", info_path.string(), " exists but is not valid JSON (", e.what(), ")");
  }
  PONY_CHECK(j.is_object(), "prep: ", info_path.string(), " is not a JSON object");
  if (j.contains("image_size"))
    PONY_CHECK(json_integer<int>(j["image_size"]) == size, "prep: ", info_path.string(),
               ": image_size is ", j["image_size"].dump(), " but --size is ", size,
               "; one dataset holds one crop size");
  if (j.contains("source"))
    PONY_CHECK(j["source"] == "video", "prep: ", info_path.string(), ": source is ", j["source"].dump(),
               ", not \"video\"; write prepared videos to another dataset folder");
}

std::string zero_padded(int64_t v, int width) {
  std::string s = std::to_string(v);
  return s.size() >= size_t(width) ? s : std::string(size_t(width) - s.size(), '0') + s;
}

// Removes the staging folder unless the run completed.
struct StagingGuard {
  std::filesystem::path dir;
  bool keep = false;
  ~StagingGuard() {
    if (keep || dir.empty()) return;
    std::error_code ec;
    std::filesystem::remove_all(dir, ec);
  }
};

struct CropJob {
  size_t instance = 0;  // index into summary.instances
  size_t sequence = 0;  // index into its sequences
  int id = 0;
  cv::Rect crop;
};

}  // namespace

PrepSummary run_prep(const PrepOptions& o) {
  check_options(o);
  const std::string prefix = sequence_prefix(o);
  const auto info_path = o.out / "dataset.json";
  check_existing_info(info_path, o.size);

  // Pass 1: read, check and measure everything before writing anything.
  VideoReader video(o.video);
  MaskSource masks(o.masks);
  MotionMeter meter(o.flow_max_side);
  TrackSet tracks;
  const bool need_flow = o.min_motion > 0;
  const int64_t n_masks = masks.frame_count();
  int64_t t = 0;
  {
    Progress progress("prep: measuring", n_masks, "frames", o.progress);
    cv::Mat rgb, grey, prev_grey;
    std::vector<InstanceMask> prev;
    for (; video.read(rgb); ++t) {
      if (t >= n_masks) {
        while (video.skip()) {
        }
        throw_error("prep: mask folder ", o.masks.string(), " holds masks for ", n_masks, " frames (", masks.layout_name(),
                    " layout) but video ", o.video.string(), " has ", video.frames_read(), " frames");
      }
      std::vector<InstanceMask> inst = masks.read(t, video.size());
      tracks.add_frame(t, inst, o.overlap);
      cv::cvtColor(rgb, grey, cv::COLOR_RGB2GRAY);
      if (need_flow && t >= 1) {
        if (t == 1) {  // frame 0 has no predecessor: its motion is the flow towards frame 1
          const cv::Mat f = meter.flow(prev_grey, grey);
          for (const auto& m : prev) tracks.set_motion(m.id, 0, meter.median_magnitude(f, m.mask));
        }
        const cv::Mat f = meter.flow(grey, prev_grey);
        for (const auto& m : inst) tracks.set_motion(m.id, t, meter.median_magnitude(f, m.mask));
      }
      std::swap(grey, prev_grey);
      prev = std::move(inst);
      progress.tick();
    }
    progress.finish();
  }
  PONY_CHECK(t == n_masks, "prep: mask folder ", o.masks.string(), " holds masks for ", n_masks, " frames (",
             masks.layout_name(), " layout) but video ", o.video.string(), " has ", t, " frames");
  tracks.finish(t);

  PrepSummary summary;
  summary.frames = t;
  summary.fps = video.fps();
  summary.width = video.size().width;
  summary.height = video.size().height;
  summary.mask_layout = masks.layout_name();
  summary.split_dir = o.out / o.split;

  // Plan the sequences and their crops.
  std::map<int64_t, std::vector<CropJob>> jobs;  // by video frame
  for (const auto& [id, track] : tracks.tracks()) {
    InstanceSummary is;
    is.id = id;
    is.plan = plan_track(track, need_flow ? o.min_motion : 0.0, o.min_length);
    const size_t instance_index = summary.instances.size();
    for (size_t s = 0; s < is.plan.segments.size(); ++s) {
      const Segment& seg = is.plan.segments[s];
      std::vector<SquareBox> boxes;
      for (int64_t f = seg.first; f <= seg.last; ++f) {
        const cv::Rect& b = track.frames[size_t(f)].box;
        boxes.push_back({b.x + b.width / 2.0, b.y + b.height / 2.0, double(std::max(b.width, b.height))});
      }
      boxes = smooth_boxes(boxes, o.smooth);
      is.sequences.push_back({prefix + "_" + std::to_string(id) + "_" + zero_padded(int64_t(s), 3), seg.first,
                              seg.length()});
      for (int64_t f = seg.first; f <= seg.last; ++f)
        jobs[f].push_back({instance_index, s, id, crop_rect(boxes[size_t(f - seg.first)], o.margin)});
    }
    summary.instances.push_back(std::move(is));
  }

  // Pass 2: write the crops into a staging folder.
  StagingGuard staging{o.out / (".prep-" + prefix + "-" + o.split + ".tmp")};
  {
    std::error_code ec;
    std::filesystem::remove_all(staging.dir, ec);
    std::filesystem::create_directories(staging.dir, ec);
    PONY_CHECK(!ec, "prep: cannot create ", staging.dir.string(), " (", ec.message(), ")");
  }
  for (const auto& is : summary.instances)
    for (const auto& seq : is.sequences) std::filesystem::create_directories(staging.dir / seq.name);
  const int id_width = std::max<int>(6, int(std::to_string(std::max<int64_t>(t - 1, 0)).size()));
  if (!jobs.empty()) {
    int64_t total = 0;
    for (const auto& [f, js] : jobs) total += int64_t(js.size());
    Progress progress("prep: writing", total, "crops", o.progress);
    VideoReader again(o.video);
    const int64_t last = jobs.rbegin()->first;
    cv::Mat rgb;
    for (int64_t f = 0; f <= last; ++f) {
      auto it = jobs.find(f);
      if (it == jobs.end()) {
        PONY_CHECK(again.skip(), "prep: video ", o.video.string(), " ended at frame ", f, " when read again");
        continue;
      }
      PONY_CHECK(again.read(rgb), "prep: video ", o.video.string(), " ended at frame ", f, " when read again");
      const std::vector<InstanceMask> inst = masks.read(f, again.size());
      for (const CropJob& job : it->second) {
        const InstanceMask* mask = nullptr;
        for (const auto& m : inst)
          if (m.id == job.id) mask = &m;
        PONY_CHECK(mask, "prep: instance ", job.id, " vanished from ", masks.describe(f), " between two reads");
        const CropOutput c = make_crop(rgb, mask->mask, job.crop, o.size, f);
        const auto dir = staging.dir / summary.instances[job.instance].sequences[job.sequence].name;
        const std::string stem = zero_padded(f, id_width);
        write_image_atomic(dir / (stem + "_rgb.png"), c.rgb);
        write_image_atomic(dir / (stem + "_mask.png"), c.mask);
        write_text_atomic(dir / (stem + "_box.txt"), format_box(c.box));
        ++summary.frames_written;
        progress.tick();
      }
    }
    progress.finish();
  }

  // Features (--weights): PCA-16 of the ViT keys over the foreground patches of every crop written,
  // into the staging folder, so that a failure here leaves the dataset untouched.
  if (!o.weights.empty() && summary.frames_written > 0) {
    auto model = load_pretrained_vit(o.weights.string());
    std::vector<features::Feat16Job> fjobs;
    for (const auto& is : summary.instances)
      for (const auto& seq : is.sequences)
        for (const auto& e : std::filesystem::directory_iterator(staging.dir / seq.name)) {
          const std::string n = e.path().filename().string();
          if (n.size() <= 8 || n.compare(n.size() - 8, 8, "_rgb.png") != 0) continue;
          const std::string stem = (e.path().parent_path() / n.substr(0, n.size() - 8)).string();
          fjobs.push_back({e.path(), stem + "_mask.png", stem + "_feat16.png"});
        }
    std::sort(fjobs.begin(), fjobs.end(), [](const auto& a, const auto& b) { return a.image < b.image; });
    Progress progress("prep: features", int64_t(fjobs.size()), "crops", o.progress);
    features::Feat16Options fo;
    fo.size = o.size;
    fo.on_image = [&](size_t, size_t, bool first_pass) {
      if (first_pass) progress.tick();
    };
    const features::Pca pca = features::write_feat16(*model, fjobs, fo);
    progress.finish();
    summary.feature_patches = pca.fitted_patches;
  }

  // Commit: move the complete sequences into place, then dataset.json.
  std::filesystem::create_directories(summary.split_dir);
  for (const auto& is : summary.instances) {
    for (const auto& seq : is.sequences) {
      const auto target = summary.split_dir / seq.name;
      std::error_code ec;
      std::filesystem::remove_all(target, ec);
      std::filesystem::rename(staging.dir / seq.name, target, ec);
      PONY_CHECK(!ec, "prep: cannot move ", (staging.dir / seq.name).string(), " to ", target.string(), " (",
                 ec.message(), ")");
    }
  }
  DatasetInfo info;
  info.species = o.species;
  info.source = "video";
  info.feature = o.weights.empty() ? "none" : "dino-pca16";
  info.image_size = o.size;
  info.fps = summary.fps;
  nlohmann::ordered_json extra;
  extra["prep"] = {{"video", o.video.filename().string()},
                   {"mask_layout", summary.mask_layout},
                   {"min_motion_px", o.min_motion},
                   {"motion", "median DIS optical-flow magnitude inside the mask, full-frame pixels per frame"},
                   {"smooth_frames", o.smooth},
                   {"margin", o.margin},
                   {"min_length", o.min_length},
                   {"sharpness", "variance of the Laplacian of the grey crop"}};
  if (!o.weights.empty())
    extra["prep"]["features"] = {{"weights", o.weights.filename().string()},
                                 {"pca", "16 components of the last block's L2-normalised keys, fitted on the "
                                         "foreground patches of every crop of this run; background patches 0"}};
  info.extra_json = extra.dump();
  write_text_atomic(info_path, dataset_info_to_json(info));
  return summary;
}

std::string format_summary(const PrepSummary& s) {
  std::ostringstream out;
  char fps[32];
  std::snprintf(fps, sizeof fps, "%.3g", s.fps);
  out << "read " << s.frames << " frames (" << s.width << "x" << s.height << ", " << fps << " fps) with "
      << s.mask_layout << " masks; " << s.instances.size() << " instance track" << (s.instances.size() == 1 ? "" : "s")
      << "\n";
  size_t sequences = 0;
  for (const auto& is : s.instances) {
    const TrackPlan& p = is.plan;
    out << "  instance " << is.id << ": present in " << p.present << " frames, kept " << p.kept << ", dropped "
        << p.dropped_overlap << " for overlap, " << p.dropped_motion << " for low motion, " << p.dropped_short
        << " in too short segments; " << is.sequences.size() << " segment" << (is.sequences.size() == 1 ? "" : "s")
        << " written";
    for (size_t i = 0; i < is.sequences.size(); ++i)
      out << (i ? ", " : " (") << is.sequences[i].name << ": " << is.sequences[i].frames << " frames from "
          << is.sequences[i].first_frame << (i + 1 == is.sequences.size() ? ")" : "");
    out << "\n";
    sequences += is.sequences.size();
  }
  out << "wrote " << sequences << " sequences, " << s.frames_written << " frames to " << s.split_dir.string() << "\n";
  if (s.feature_patches > 0)
    out << "_feat16.png: PCA-16 of the ViT keys, fitted on " << s.feature_patches << " foreground patches\n";
  else
    out << "no _feat16.png written (no --weights; dataset.json says feature \"none\")\n";
  out << "_box.txt sharpness = variance of the Laplacian of the grey crop\n";
  return out.str();
}

}  // namespace pony::data
