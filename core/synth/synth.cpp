// synth.cpp: the `pony synth` driver of synth.h: options, asset loading, the two passes, and
// dataset.json.
#include "core/synth/synth.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <exception>
#include <limits>
#include <memory>
#include <mutex>
#include <nlohmann/json.hpp>
#include <set>
#include <sstream>

#include "autodiff/error.h"
#include "autodiff/thread_pool.h"
#include "core/data/dataset_format.h"
#include "core/synth/asset_source.h"
#include "core/synth/background.h"
#include "core/synth/camera_path.h"
#include "core/synth/crop_tracker.h"
#include "core/synth/dataset_writer.h"
#include "core/synth/frame_renderer.h"
#include "core/synth/keypoint_visibility.h"
#include "core/synth/raycast.h"
#include "core/zeroad/zeroad_animal.h"

namespace pony::data {

namespace {

namespace fs = std::filesystem;

// ---- option parsing ----

std::vector<std::string> split_list(const std::string& s) {
  std::vector<std::string> out;
  std::string cur;
  std::istringstream in(s);
  while (std::getline(in, cur, ','))
    if (!cur.empty()) out.push_back(cur);
  return out;
}

double parse_double(const std::string& name, const std::string& v) {
  try {
    size_t pos = 0;
    const double x = std::stod(v, &pos);
    if (pos == v.size() && std::isfinite(x)) return x;
  } catch (...) {
  }
  throw_error("pony synth: --", name, " expects a number, got '", v, "'");
}

int parse_int(const std::string& name, const std::string& v) {
  try {
    size_t pos = 0;
    const long long x = std::stoll(v, &pos);
    if (pos == v.size() && x >= std::numeric_limits<int>::min() && x <= std::numeric_limits<int>::max()) return int(x);
  } catch (...) {
  }
  throw_error("pony synth: --", name, " expects an integer, got '", v, "'");
}

uint64_t parse_u64(const std::string& name, const std::string& v) {
  PONY_CHECK(!v.empty() && v.size() <= 20 && v.find_first_not_of("0123456789") == std::string::npos,
             "pony synth: --", name, " expects a non-negative integer, got '", v, "'");
  try {
    return std::stoull(v);
  } catch (...) {
    throw_error("pony synth: --", name, " expects a non-negative integer, got '", v, "'");
  }
}

Range parse_range(const std::string& name, const std::string& v) {
  const auto parts = split_list(v);
  PONY_CHECK(parts.size() == 1 || parts.size() == 2, "pony synth: --", name, " expects lo,hi (or one value), got '", v,
             "'");
  Range r{parse_double(name, parts[0]), parse_double(name, parts.back())};
  PONY_CHECK(r.lo <= r.hi, "pony synth: --", name, " has lo > hi in '", v, "'");
  return r;
}

// ---- per-sequence plans ----

uint64_t splitmix64(uint64_t x) {
  x += 0x9E3779B97F4A7C15ull;
  x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ull;
  x = (x ^ (x >> 27)) * 0x94D049BB133111EBull;
  return x ^ (x >> 31);
}

uint64_t sequence_seed(uint64_t seed, int split, int index) {
  return splitmix64(splitmix64(seed) ^ splitmix64(uint64_t(split) * 0x100000001ull + uint64_t(index) + 1));
}

struct LoadedAsset {
  AssetRef ref;
  AnimalRig rig;
  BodyFrame body;
  std::vector<float> canonical_rest;
  std::vector<std::string> clips;
  std::vector<std::string> variants;                         // texture variants (may be empty)
  std::map<std::string, std::unique_ptr<AnimalRig>> coats;  // rig with each used variant's texture
};

struct SequencePlan {
  int split = 0;  // 0 train, 1 test
  int index = 0;
  std::string name;
  fs::path dir;
  Scene scene;
  LoadedAsset* asset = nullptr;  // not const: its coats are loaded as plans need them
  const AnimalRig* coat = nullptr;  // asset->rig, or a copy with the drawn texture variant
  std::string variant;              // empty: the asset's own texture
  std::string speed_from;           // GroundSpeed::from
  MotionClip clip;
  std::vector<SquareCrop> crops;
  std::unique_ptr<BackgroundCanvas> background;
};

struct FrameJob {
  SequencePlan* seq;
  int frame;
};

std::string sanitize(const std::string& s) {
  std::string out = s;
  for (char& c : out)
    if (!(std::isalnum(static_cast<unsigned char>(c)) || c == '_' || c == '-')) c = '_';
  return out;
}

Eigen::Vector3d to_world(const Eigen::Matrix4d& m, const float* p) {
  return m.topLeftCorner<3, 3>() * Eigen::Vector3d(p[0], p[1], p[2]) + m.topRightCorner<3, 1>();
}

Eigen::Matrix4d to_eigen(const Mat4& a) {
  Eigen::Matrix4d m;
  for (int i = 0; i < 16; ++i) m(i / 4, i % 4) = a[size_t(i)];
  return m;
}

// Posed world vertices and keypoints, and bone worlds, of one frame.
struct PosedFrame {
  std::vector<float> world;
  std::array<std::array<double, 3>, kNumKeypoints> keypoints{};
  std::vector<Eigen::Matrix4d> bones;
  Eigen::Matrix4d root;
};

PosedFrame pose_frame(const SequencePlan& s, const SynthOptions& o, int frame) {
  const double t = frame / o.fps;
  const AnimalRig& rig = s.asset->rig;
  const auto states = s.clip.sample(clip_time_ms(s.scene, t));
  const auto skin = skinning_matrices(rig, states);
  const auto posed = pose_vertices(rig, skin);
  const auto kps = pose_keypoints(rig, skin);
  PosedFrame p;
  p.root = root_transform(s.scene, s.asset->body, t);
  p.world.resize(posed.size());
  for (size_t v = 0; v < posed.size(); v += 3) {
    const Eigen::Vector3d w = to_world(p.root, &posed[v]);
    for (int d = 0; d < 3; ++d) p.world[v + size_t(d)] = float(w[d]);
  }
  for (int k = 0; k < kNumKeypoints; ++k) {
    const Eigen::Vector3d w = to_world(p.root, kps[size_t(k)].data());
    p.keypoints[size_t(k)] = {w.x(), w.y(), w.z()};
  }
  p.bones.resize(states.size());
  for (size_t b = 0; b < states.size(); ++b) p.bones[b] = p.root * to_eigen(to_matrix(states[b]));
  return p;
}

CameraPathOptions path_options(const SynthOptions& o) {
  CameraPathOptions c;
  c.full_width = o.full_width;
  c.full_height = o.full_height;
  c.frames = o.frames;
  c.fps = o.fps;
  return c;
}

// Pass 1: raw boxes in the full frame, smoothed into crops.
void plan_crops(SequencePlan& s, const SynthOptions& o) {
  std::vector<PixelBox> boxes(size_t(o.frames));
  for (int f = 0; f < o.frames; ++f) {
    const PosedFrame p = pose_frame(s, o, f);
    const PinholeCamera cam = full_frame_camera(s.scene, s.asset->body, path_options(o), f);
    PixelBox b{std::numeric_limits<double>::infinity(), std::numeric_limits<double>::infinity(),
               -std::numeric_limits<double>::infinity(), -std::numeric_limits<double>::infinity()};
    for (size_t v = 0; v < p.world.size(); v += 3) {
      double depth = 0;
      const Eigen::Vector2d uv = cam.project(to_world(Eigen::Matrix4d::Identity(), &p.world[v]), &depth);
      PONY_CHECK(depth > 0, "pony synth: sequence ", s.name, " frame ", f, ": the animal reaches behind the camera");
      b.x0 = std::min(b.x0, uv.x());
      b.y0 = std::min(b.y0, uv.y());
      b.x1 = std::max(b.x1, uv.x());
      b.y1 = std::max(b.y1, uv.y());
    }
    boxes[size_t(f)] = b;
  }
  s.crops = smooth_crops(boxes);
}

// Pass 2: one frame, rendered and written.
void render_and_write(const SequencePlan& s, const SynthOptions& o, int frame) {
  const PosedFrame p = pose_frame(s, o, frame);
  const PinholeCamera full = full_frame_camera(s.scene, s.asset->body, path_options(o), frame);
  const SquareCrop& crop = s.crops[size_t(frame)];
  const PinholeCamera cam = crop_camera(full, crop.cx, crop.cy, crop.side, o.size);

  // The backdrop scrolls with where the crop camera looks.
  const Eigen::Vector3d fwd = -cam.w2c.block<1, 3>(2, 0).transpose();
  const double yaw = std::atan2(fwd.x(), fwd.z()), pitch = std::asin(std::clamp(fwd.y(), -1.0, 1.0));
  const cv::Mat bg = s.background->view(yaw, pitch, cam.focal_px());

  Light light;
  light.direction = s.scene.light_direction;
  light.ambient = s.scene.ambient;
  light.diffuse = s.scene.diffuse;
  const AnimalRig& rig = s.asset->rig;
  RenderedFrame r = render_frame(*s.coat, p.world, s.asset->canonical_rest, cam, light, bg, o.spp);

  const MeshRaycaster mesh(p.world.data(), rig.num_vertices(), rig.faces.data(), rig.num_faces());
  const auto vis = keypoint_visibility(mesh, cam, p.keypoints, kKeypointToleranceBodyLengths * s.asset->body.length);

  FrameRecord out;
  out.rgb = r.rgb;
  out.mask = r.mask;
  out.features = std::move(r.features);
  out.box.frame_id = frame;
  out.box.crop_x0 = crop.x0();
  out.box.crop_y0 = crop.y0();
  out.box.crop_w = out.box.crop_h = crop.side;
  out.box.full_w = o.full_width;
  out.box.full_h = o.full_height;
  out.box.sharpness = image_sharpness(r.rgb);
  GroundTruth& gt = out.gt;
  gt.asset = rig.name;
  gt.species = rig.species;
  gt.clip = s.clip.name.empty() ? s.scene.clip : s.clip.name;
  gt.frame = frame;
  gt.fov_y_deg = cam.fov_y_deg;
  for (int i = 0; i < 16; ++i) gt.w2c[size_t(i)] = cam.w2c(i / 4, i % 4);
  gt.image_size = o.size;
  for (int k = 0; k < kNumKeypoints; ++k) {
    const auto& w = p.keypoints[size_t(k)];
    const Eigen::Vector3d c = cam.to_camera(Eigen::Vector3d(w[0], w[1], w[2]));
    const auto uv = project_to_crop({c.x(), c.y(), c.z()}, cam.fov_y_deg, o.size);
    gt.keypoints_2d.push_back({uv[0], uv[1], double(vis[size_t(k)])});
    gt.keypoints_3d.push_back(w);
  }
  for (int b = 0; b < rig.num_bones(); ++b) {
    GroundTruthBone bone;
    bone.name = rig.bone_names[size_t(b)];
    bone.parent = rig.bone_parent[size_t(b)];
    for (int i = 0; i < 16; ++i) bone.world[size_t(i)] = p.bones[size_t(b)](i / 4, i % 4);
    gt.bones.push_back(std::move(bone));
  }
  write_frame_files(s.dir, frame_id(frame), out);
}

// Runs fn(i) for i in [0, n) in the pool; rethrows the error of the lowest failing index.
template <class Fn>
void parallel_each(int64_t n, Fn&& fn) {
  std::mutex mu;
  int64_t first_bad = -1;
  std::exception_ptr error;
  ThreadPool::global().parallel_for(0, n, 1, [&](int64_t b, int64_t e) {
    for (int64_t i = b; i < e; ++i) {
      try {
        fn(i);
      } catch (...) {
        std::lock_guard<std::mutex> lock(mu);
        if (first_bad < 0 || i < first_bad) {
          first_bad = i;
          error = std::current_exception();
        }
        return;
      }
    }
  });
  if (error) std::rethrow_exception(error);
}

// The images of --backgrounds, or an error that names the option.
std::vector<fs::path> background_folder(const fs::path& dir) {
  try {
    return list_background_images(dir);
  } catch (const Error& e) {
    throw_error("pony synth: --backgrounds: ", e.what());
  }
}

std::vector<CameraMode> camera_modes(const std::string& s) {
  if (s == "orbit") return {CameraMode::kOrbit};
  if (s == "follow") return {CameraMode::kFollow};
  if (s == "static") return {CameraMode::kStatic};
  if (s == "mixed") return {CameraMode::kOrbit, CameraMode::kFollow, CameraMode::kStatic};
  throw_error("pony synth: --camera must be orbit, follow, static or mixed, got '", s, "'");
}

nlohmann::ordered_json options_json(const SynthOptions& o, const std::string& species,
                                    const std::vector<std::string>& clips) {
  nlohmann::ordered_json j;
  j["source"] = o.source;
  j["species"] = species;
  j["sequences"] = o.sequences;
  j["test_sequences"] = o.test_sequences;
  j["frames"] = o.frames;
  j["size"] = o.size;
  j["fps"] = o.fps;
  j["seed"] = o.seed;
  j["camera"] = o.camera;
  j["distance"] = {o.distance.lo, o.distance.hi};
  j["elevation"] = {o.elevation_deg.lo, o.elevation_deg.hi};
  j["fov"] = {o.fov_deg.lo, o.fov_deg.hi};
  j["light"] = {o.light.lo, o.light.hi};
  j["background"] = o.background;
  if (!o.backgrounds.empty()) j["backgrounds"] = o.backgrounds.string();
  j["clips"] = clips;
  j["still_weight"] = o.still_weight;
  j["spp"] = o.spp;
  j["full_size"] = {o.full_width, o.full_height};
  return j;
}

}  // namespace

const std::vector<std::string>& synth_option_names() {
  static const std::vector<std::string> k = {"source", "species", "assets", "test-assets", "sequences",
                                             "test-sequences", "frames", "size", "fps", "seed", "camera", "distance",
                                             "elevation", "fov", "background", "backgrounds", "light", "clips",
                                             "still-weight", "spp", "full-size", "out", "zeroad-cache"};
  return k;
}

const std::vector<std::string>& synth_flag_names() {
  static const std::vector<std::string> k = {"overwrite", "quiet"};
  return k;
}

SynthOptions synth_options_from_strings(const std::map<std::string, std::string>& values) {
  SynthOptions o;
  const auto& names = synth_option_names();
  const auto& flags = synth_flag_names();
  for (const auto& [k, v] : values) {
    const bool is_flag = std::find(flags.begin(), flags.end(), k) != flags.end();
    PONY_CHECK(is_flag || std::find(names.begin(), names.end(), k) != names.end(), "pony synth: unknown option --", k);
    if (k == "source") o.source = v;
    else if (k == "species") o.species = v;
    else if (k == "assets") o.assets = split_list(v);
    else if (k == "test-assets") o.test_assets = split_list(v);
    else if (k == "sequences") o.sequences = parse_int(k, v);
    else if (k == "test-sequences") o.test_sequences = parse_int(k, v);
    else if (k == "frames") o.frames = parse_int(k, v);
    else if (k == "size") o.size = parse_int(k, v);
    else if (k == "fps") o.fps = parse_double(k, v);
    else if (k == "seed") o.seed = parse_u64(k, v);
    else if (k == "camera") o.camera = v;
    else if (k == "distance") o.distance = parse_range(k, v);
    else if (k == "elevation") o.elevation_deg = parse_range(k, v);
    else if (k == "fov") o.fov_deg = parse_range(k, v);
    else if (k == "light") o.light = parse_range(k, v);
    else if (k == "background") o.background = v;
    else if (k == "backgrounds") o.backgrounds = v;
    else if (k == "clips") o.clips = split_list(v);
    else if (k == "still-weight") o.still_weight = parse_double(k, v);
    else if (k == "spp") o.spp = parse_int(k, v);
    else if (k == "full-size") {
      const auto wh = split_list(v);
      PONY_CHECK(wh.size() == 2, "pony synth: --full-size expects W,H, got '", v, "'");
      o.full_width = parse_int(k, wh[0]);
      o.full_height = parse_int(k, wh[1]);
    } else if (k == "out") o.out = v;
    else if (k == "zeroad-cache") o.zeroad_cache = v;
    else if (k == "overwrite") o.overwrite = true;
    else if (k == "quiet") o.progress = Progress::Mode::kQuiet;
  }
  validate_synth_options(o);
  return o;
}

void validate_synth_options(const SynthOptions& o) {
  PONY_CHECK(o.source == "procedural" || o.source == "0ad", "pony synth: --source must be procedural or 0ad, got '",
             o.source, "'");
  PONY_CHECK(!o.out.empty(), "pony synth: --out DIR is required");
  PONY_CHECK(o.sequences >= 1 && o.sequences <= 100000, "pony synth: --sequences ", o.sequences, " not in [1, 100000]");
  PONY_CHECK(o.test_sequences >= 0 && o.test_sequences <= 100000, "pony synth: --test-sequences ", o.test_sequences,
             " not in [0, 100000]");
  PONY_CHECK(o.frames >= 2 && o.frames <= 100000, "pony synth: --frames ", o.frames,
             " not in [2, 100000] (sequences of fewer than 2 frames are skipped by the loader)");
  PONY_CHECK(o.size >= 16 && o.size <= 2048, "pony synth: --size ", o.size, " not in [16, 2048]");
  PONY_CHECK(o.fps > 0 && o.fps <= 240, "pony synth: --fps ", o.fps, " not in (0, 240]");
  PONY_CHECK(o.spp >= 1 && o.spp <= 4, "pony synth: --spp ", o.spp, " not in [1, 4]");
  PONY_CHECK(o.full_width >= 16 && o.full_height >= 16 && o.full_width <= 16384 && o.full_height <= 16384,
             "pony synth: --full-size ", o.full_width, ",", o.full_height, " not in [16, 16384]");
  camera_modes(o.camera);
  PONY_CHECK(o.distance.lo >= 0.5 && o.distance.hi <= 100, "pony synth: --distance ", o.distance.lo, ",",
             o.distance.hi, " (body lengths) not in [0.5, 100]");
  PONY_CHECK(o.elevation_deg.lo >= -30 && o.elevation_deg.hi <= 80, "pony synth: --elevation ", o.elevation_deg.lo,
             ",", o.elevation_deg.hi, " (deg) not in [-30, 80]");
  PONY_CHECK(o.fov_deg.lo >= 5 && o.fov_deg.hi <= 90, "pony synth: --fov ", o.fov_deg.lo, ",", o.fov_deg.hi,
             " (deg) not in [5, 90]");
  PONY_CHECK(o.light.lo >= 0 && o.light.hi <= 1, "pony synth: --light ", o.light.lo, ",", o.light.hi,
             " (ambient) not in [0, 1]");
  if (o.background != "solid" && o.background != "noise" && o.background != "mixed") {
    std::error_code ec;
    PONY_CHECK(fs::is_directory(o.background, ec), "pony synth: --background must be solid, noise, mixed or a directory of images, got '",
               o.background, "'");
  }
  PONY_CHECK(o.still_weight >= 0 && o.still_weight <= 100, "pony synth: --still-weight ", o.still_weight,
             " not in [0, 100]");
  if (!o.backgrounds.empty()) {
    PONY_CHECK(o.background == "mixed", "pony synth: --backgrounds adds images to --background mixed, but --background is '",
               o.background, "'");
    background_folder(o.backgrounds);
  }
}

SynthSummary run_synth(const SynthOptions& o) {
  validate_synth_options(o);
  const auto t0 = std::chrono::steady_clock::now();
  const bool zeroad = o.source == "0ad";
  const std::string species = !o.species.empty() ? o.species : (zeroad ? "horse" : "quadruped");
  const std::vector<std::string> clip_requests = o.clips.empty() ? default_clips(o.source) : o.clips;

  // Assets.
  std::unique_ptr<AssetSource> source;
  std::vector<AssetRef> train_refs, test_refs;
  fs::path cache = o.zeroad_cache;
  if (zeroad) {
    if (cache.empty()) cache = zeroad_cache_dir();
    source = make_zeroad_source(cache);
    resolve_zeroad_assets(cache, species, o.assets, o.test_assets, o.test_sequences > 0, train_refs, test_refs);
  } else {
    source = make_procedural_source(species);
    resolve_procedural_assets(o.assets, o.test_assets, o.test_sequences > 0, train_refs, test_refs);
  }
  const bool test_reuses_train = test_refs.empty();
  std::vector<std::unique_ptr<LoadedAsset>> assets;
  auto load_all = [&](const std::vector<AssetRef>& refs) {
    std::vector<LoadedAsset*> out;
    for (const auto& r : refs) {
      auto a = std::make_unique<LoadedAsset>();
      a->ref = r;
      a->rig = source->load(r);
      a->rig.validate();
      a->ref.name = a->rig.name;
      a->body = body_frame(a->rig);
      a->canonical_rest = canonical_rest_positions(a->rig);
      a->clips = source->clips(a->ref, clip_requests);
      a->variants = source->texture_variants(a->ref);
      out.push_back(a.get());
      assets.push_back(std::move(a));
    }
    return out;
  };
  const std::vector<LoadedAsset*> split_assets[2] = {
      load_all(train_refs), test_reuses_train ? std::vector<LoadedAsset*>{} : load_all(test_refs)};
  auto assets_of = [&](int split) -> const std::vector<LoadedAsset*>& {
    return split == 1 && test_reuses_train ? split_assets[0] : split_assets[split];
  };

  // Backgrounds.
  SceneOptions so;
  so.camera_modes = camera_modes(o.camera);
  so.distance = o.distance;
  so.elevation_deg = o.elevation_deg;
  so.fov_deg = o.fov_deg;
  so.ambient = o.light;
  so.frames = o.frames;
  so.fps = o.fps;
  so.still_clip_weight = o.still_weight;
  std::vector<fs::path> images;
  if (o.background == "solid") so.backgrounds = {BackgroundKind::kSolid};
  else if (o.background == "noise") so.backgrounds = {BackgroundKind::kNoise};
  else if (o.background == "mixed" && o.backgrounds.empty()) so.backgrounds = {BackgroundKind::kSolid, BackgroundKind::kNoise};
  else if (o.background == "mixed") {
    images = background_folder(o.backgrounds);
    so.backgrounds = {BackgroundKind::kSolid, BackgroundKind::kNoise, BackgroundKind::kImage};
    so.num_background_images = int(images.size());
  } else {
    images = list_background_images(o.background);
    so.backgrounds = {BackgroundKind::kImage};
    so.num_background_images = int(images.size());
  }

  // Output directory.
  std::error_code ec;
  if (fs::exists(o.out, ec)) {
    PONY_CHECK(fs::is_directory(o.out, ec), "pony synth: --out '", o.out.string(), "' exists and is not a directory");
    const bool empty = fs::directory_iterator(o.out) == fs::directory_iterator();
    PONY_CHECK(empty || o.overwrite, "pony synth: --out '", o.out.string(),
               "' is not empty (pass --overwrite to replace its dataset)");
    if (!empty) {
      fs::remove_all(o.out / "train", ec);
      fs::remove_all(o.out / "test", ec);
      fs::remove(o.out / "dataset.json", ec);
    }
  }

  // Plans.
  std::vector<std::unique_ptr<SequencePlan>> plans;
  const int counts[2] = {o.sequences, o.test_sequences};
  for (int split = 0; split < 2; ++split) {
    const auto& pool = assets_of(split);
    std::vector<std::vector<std::string>> clips_per_asset;
    for (const auto* a : pool) clips_per_asset.push_back(a->clips);
    for (int i = 0; i < counts[split]; ++i) {
      auto p = std::make_unique<SequencePlan>();
      p->split = split;
      p->index = i;
      p->scene = draw_scene(so, clips_per_asset, sequence_seed(o.seed, split, i));
      p->asset = pool[size_t(p->scene.asset)];
      char idx[16];
      std::snprintf(idx, sizeof idx, "%04d", i);
      p->name = std::string(idx) + "_" + sanitize(p->asset->rig.name) + "_" + sanitize(p->scene.clip);
      p->dir = o.out / (split == 0 ? "train" : "test") / p->name;
      plans.push_back(std::move(p));
    }
  }
  // Coats: each sequence's own draw among its asset's variants; each used variant loaded once.
  for (auto& p : plans) {
    LoadedAsset& asset = *p->asset;
    p->coat = &asset.rig;
    if (asset.variants.empty()) continue;
    p->variant = asset.variants[size_t(p->scene.coat_seed % asset.variants.size())];
    auto& coat = asset.coats[p->variant];
    if (!coat) {
      coat = std::make_unique<AnimalRig>(asset.rig);
      coat->texture = source->texture(asset.ref, p->variant);
      PONY_CHECK(!coat->texture.empty() || coat->uvs.empty(), "pony synth: texture variant '", p->variant, "' of ",
                 asset.rig.name, " has no image");
    }
    p->coat = coat.get();
  }

  // Pass 1 per sequence: clip, backdrop, crops.
  parallel_each(int64_t(plans.size()), [&](int64_t i) {
    SequencePlan& p = *plans[size_t(i)];
    p.clip = source->clip(p.asset->rig, p.asset->ref, p.scene.clip, p.scene.clip_seed);
    PONY_CHECK(p.clip.num_bones == p.asset->rig.num_bones() && p.clip.num_frames >= 1, "pony synth: clip '",
               p.scene.clip, "' does not fit asset ", p.asset->rig.name);
    const GroundSpeed g = source->ground_speed(p.asset->rig, p.asset->ref, p.scene.clip, p.scene.clip_seed, p.clip);
    p.scene.speed = root_speed(p.scene, p.asset->body, g.speed);
    p.speed_from = g.from;
    p.background = std::make_unique<BackgroundCanvas>(p.scene, images, o.size);
    plan_crops(p, o);
  });
  for (auto& p : plans) {
    fs::create_directories(p->dir, ec);
    PONY_CHECK(!ec, "pony synth: cannot create ", p->dir.string(), ": ", ec.message());
  }

  // Pass 2 over every frame of every sequence.
  std::vector<FrameJob> jobs;
  for (auto& p : plans)
    for (int f = 0; f < o.frames; ++f) jobs.push_back({p.get(), f});
  {
    Progress progress("pony synth", int64_t(jobs.size()), "frames", o.progress);
    parallel_each(int64_t(jobs.size()), [&](int64_t i) {
      render_and_write(*jobs[size_t(i)].seq, o, jobs[size_t(i)].frame);
      progress.tick();
    });
    progress.finish();
  }

  // dataset.json, last.
  DatasetInfo info;
  info.species = species;
  info.source = o.source;
  info.image_size = o.size;
  info.fps = o.fps;
  nlohmann::ordered_json extra;
  extra["generator"] = "pony synth";
  if (zeroad) {
    extra["licence"] = kZeroAdLicence;
    extra["attribution"] = kZeroAdAttribution;
  }
  extra["seed"] = o.seed;
  extra["frames_per_sequence"] = o.frames;
  extra["full_size"] = {o.full_width, o.full_height};
  extra["crop_camera"] =
      "the full-frame camera re-pointed at the crop centre with its fov spanning the crop; _box.txt is that crop in "
      "full-frame pixels, approximately a crop of the full frame";
  extra["keypoint_visibility_tolerance_body_lengths"] = kKeypointToleranceBodyLengths;
  for (int split = 0; split < 2; ++split) {
    nlohmann::ordered_json sj;
    std::set<std::string> clips_used;
    nlohmann::ordered_json seqs = nlohmann::ordered_json::array();
    for (const auto& p : plans) {
      if (p->split != split) continue;
      clips_used.insert(p->scene.clip);
      nlohmann::ordered_json q = {{"name", p->name},
                                  {"asset", p->asset->rig.name},
                                  {"clip", p->scene.clip},
                                  {"camera", camera_mode_name(p->scene.camera)},
                                  {"background", background_kind_name(p->scene.background)}};
      if (!p->variant.empty()) q["texture_variant"] = p->variant;
      q["speed_body_lengths_per_s"] = p->scene.speed;
      q["speed_from"] = p->speed_from;
      seqs.push_back(std::move(q));
    }
    std::vector<std::string> asset_names;
    for (const auto* a : assets_of(split)) asset_names.push_back(a->rig.name);
    sj["assets"] = asset_names;
    sj["clips"] = std::vector<std::string>(clips_used.begin(), clips_used.end());
    sj["sequences"] = seqs;
    if (split == 1) sj["assets_held_out"] = !test_reuses_train;
    extra[split == 0 ? "train" : "test"] = sj;
  }
  extra["options"] = options_json(o, species, clip_requests);
  info.extra_json = extra.dump();
  write_text_atomic(o.out / "dataset.json", dataset_info_to_json(info));

  SynthSummary sum;
  sum.train_sequences = o.sequences;
  sum.test_sequences = o.test_sequences;
  sum.frames = int64_t(jobs.size());
  sum.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return sum;
}

}  // namespace pony::data
