// zeroad_animal.cpp: 0 A.D. animals as AnimalRigs and MotionClips (zeroad_animal.h): finds the
// mesh, skeleton, texture and clips of an asset in the cache and undoes 0 A.D.'s mirror.
#include "core/zeroad/zeroad_animal.h"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <set>

#include <opencv2/imgproc.hpp>

#include "autodiff/error.h"
#include "core/zeroad/actor_xml.h"
#include "core/zeroad/dds.h"
#include "core/zeroad/pmd.h"
#include "core/zeroad/psa.h"
#include "core/zeroad/skeleton_xml.h"
#include "core/zeroad/zeroad_keypoints.h"

namespace pony::data {

const char* const kZeroAdLicence = "CC-BY-SA 3.0";
const char* const kZeroAdAttribution =
    "0 A.D. art (c) Wildfire Games (https://www.wildfiregames.com/), from Debian's 0ad-data 0.0.26, "
    "licensed under CC-BY-SA 3.0 (https://creativecommons.org/licenses/by-sa/3.0/)";

namespace {

namespace fs = std::filesystem;

constexpr const char* kMeshSuffix = ".dae.cached.pmd";
constexpr const char* kClipSuffix = ".dae.cached.psa";

fs::path mesh_path(const fs::path& cache, const std::string& asset) {
  return cache / "art/meshes/skeletal" / (asset + kMeshSuffix);
}

std::string species_of(const std::string& asset) { return asset.substr(0, asset.find('_')); }

bool starts_with(const std::string& s, const std::string& prefix) { return s.rfind(prefix, 0) == 0; }

// Files in dir (not recursive) whose name ends with suffix, as stems, sorted.
std::vector<std::string> stems(const fs::path& dir, const std::string& suffix) {
  std::vector<std::string> out;
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) return out;
  for (const auto& entry : fs::directory_iterator(dir, ec)) {
    const std::string name = entry.path().filename().string();
    if (name.size() > suffix.size() && name.compare(name.size() - suffix.size(), suffix.size(), suffix) == 0)
      out.push_back(name.substr(0, name.size() - suffix.size()));
  }
  std::sort(out.begin(), out.end());
  return out;
}

// The mirror x -> -x: M T M for a rigid transform T, with M = diag(-1, 1, 1).
RigidTransform unmirror(const RigidTransform& s) {
  RigidTransform out = s;
  out.t[0] = -s.t[0];
  out.q[1] = -s.q[1];
  out.q[2] = -s.q[2];
  return out;
}

// The standard skeleton with the mesh's bone count: the file named after the species first, then
// files named after a prefix of the asset, then any other.
ZeroAdSkeleton find_skeleton(const fs::path& cache, const std::string& asset, size_t num_bones, fs::path& chosen) {
  const fs::path dir = cache / "art/skeletons";
  std::vector<std::string> names = stems(dir, ".xml");
  auto rank = [&](const std::string& stem) {
    if (stem == species_of(asset)) return 0;
    if (starts_with(asset, stem)) return 1;
    return 2;
  };
  std::stable_sort(names.begin(), names.end(), [&](const std::string& a, const std::string& b) { return rank(a) < rank(b); });
  for (const std::string& stem : names) {
    const fs::path path = dir / (stem + ".xml");
    const ZeroAdSkeletonFile file = read_skeleton_xml(path);
    for (const ZeroAdSkeleton& s : file.standard)
      if (s.bone_names.size() == num_bones) {
        chosen = path;
        return s;
      }
  }
  throw_error(mesh_path(cache, asset).string(), ": no skeleton in ", dir.string(), " has the mesh's ", num_bones, " bones");
}

fs::path texture_path(const fs::path& cache, const std::string& file) {
  const fs::path base = cache / "art/textures/skins" / file;
  fs::path cached = base;
  cached += ".cached.dds";
  std::error_code ec;
  if (fs::exists(cached, ec)) return cached;
  if (fs::exists(base, ec) && base.extension() == ".dds") return base;
  return cached;
}

// (variant, texture) of the species' fauna actors whose mesh is `mesh` ("skeletal/<asset>.dae";
// empty = any mesh), without repeated textures.
void collect_textures(const fs::path& cache, const std::string& mesh, const std::string& species,
                      std::vector<std::pair<std::string, std::string>>& out) {
  const fs::path art = cache / "art";
  for (const std::string& stem : stems(art / "actors/fauna", ".xml")) {
    if (!starts_with(stem, species)) continue;
    const ZeroAdActor actor = read_actor_xml(art / "actors/fauna" / (stem + ".xml"));
    if (!mesh.empty() && actor.mesh() != mesh) continue;
    for (const auto& group : actor.groups)
      for (const ZeroAdVariant& raw : group) {
        const ZeroAdVariant v = resolve_variant(art, raw);
        const std::string tex = v.texture("baseTex");
        if (tex.empty()) continue;
        const bool seen = std::any_of(out.begin(), out.end(), [&](const auto& p) { return p.second == tex; });
        if (!seen) out.emplace_back(v.name.empty() ? stem : v.name, tex);
      }
  }
}

}  // namespace

fs::path zeroad_cache_dir() {
  if (const char* c = std::getenv("PONY_CACHE"); c && *c) return fs::path(c) / "0ad";
  const char* home = std::getenv("HOME");
  return fs::path(home && *home ? home : ".") / ".cache/ponymation/0ad";
}

bool zeroad_cache_ready(const fs::path& cache) {
  std::error_code ec;
  return fs::exists(mesh_path(cache, "horse"), ec) && fs::exists(cache / "art/skeletons/horse.xml", ec) &&
         fs::exists(cache / "art/animation/quadraped" / (std::string("horse_walk") + kClipSuffix), ec);
}

std::vector<std::string> zeroad_assets(const fs::path& cache, const std::string& species) {
  std::vector<std::string> out;
  for (const std::string& stem : stems(cache / "art/meshes/skeletal", kMeshSuffix))
    if (stem == species || starts_with(stem, species + "_")) out.push_back(stem);
  return out;
}

std::vector<std::string> zeroad_clips(const fs::path& cache, const std::string& asset) {
  const PmdMesh mesh = read_pmd(mesh_path(cache, asset));
  std::vector<std::string> out;
  const fs::path dir = cache / "art/animation/quadraped";
  for (const std::string& stem : stems(dir, kClipSuffix)) {
    if (!starts_with(stem, species_of(asset) + "_")) continue;
    if (read_psa_header(dir / (stem + kClipSuffix)).num_bones == int(mesh.bones.size())) out.push_back(stem);
  }
  return out;
}

std::vector<std::pair<std::string, std::string>> zeroad_texture_variants(const fs::path& cache, const std::string& asset) {
  std::vector<std::pair<std::string, std::string>> out;
  const std::string species = species_of(asset);
  collect_textures(cache, "skeletal/" + asset + ".dae", species, out);
  if (!out.empty()) return out;
  // No fauna actor uses this mesh (horse_barb serves unit actors, which the cache leaves out).
  // 0 A.D. paints all meshes of a species on one skin atlas, so borrow every species skin.
  collect_textures(cache, "", species, out);
  return out;
}

AnimalRig load_zeroad_animal(const fs::path& cache, const std::string& asset, const std::string& texture_variant) {
  const fs::path path = mesh_path(cache, asset);
  std::error_code ec;
  PONY_CHECK(fs::exists(path, ec), path.string(), ": no such 0 A.D. mesh (run scripts/fetch-0ad --species ",
             species_of(asset), ")");
  const PmdMesh mesh = read_pmd(path);
  PONY_CHECK(mesh.num_uv_sets >= 1, path.string(), ": mesh has no UV set");
  fs::path skeleton_file;
  const ZeroAdSkeleton skeleton = find_skeleton(cache, asset, mesh.bones.size(), skeleton_file);

  AnimalRig rig;
  rig.name = asset;
  rig.species = species_of(asset);
  rig.source = "0ad";
  const int64_t V = mesh.num_vertices();
  rig.positions = mesh.positions;
  for (int64_t v = 0; v < V; ++v) rig.positions[3 * v] = -rig.positions[3 * v];
  rig.faces = mesh.faces;
  rig.uvs.resize(size_t(V) * 2);
  for (int64_t v = 0; v < V; ++v) {
    rig.uvs[2 * v] = mesh.uvs[size_t(v) * 2 * mesh.num_uv_sets];
    rig.uvs[2 * v + 1] = 1.0f - mesh.uvs[size_t(v) * 2 * mesh.num_uv_sets + 1];
  }
  rig.bone_names = skeleton.bone_names;
  rig.bone_parent = skeleton.bone_parent;
  for (const RigidTransform& b : mesh.bones) rig.bone_rest.push_back(unmirror(b));
  rig.joints.resize(V);
  rig.weights.resize(V);
  for (int64_t v = 0; v < V; ++v) {
    float total = 0;
    for (int k = 0; k < 4; ++k) {
      const bool used = mesh.bone_ids[v][k] != 255 && mesh.weights[v][k] > 0;
      rig.joints[v][k] = used ? int(mesh.bone_ids[v][k]) : -1;
      rig.weights[v][k] = used ? mesh.weights[v][k] : 0.0f;
      total += rig.weights[v][k];
    }
    PONY_CHECK(total > 0, path.string(), ": vertex ", v, " has no bone weight");
    for (float& w : rig.weights[v]) w /= total;
  }

  // Texture: the requested variant (by variant name or texture stem), else the first.
  const auto variants = zeroad_texture_variants(cache, asset);
  std::string texture_file;
  for (const auto& [name, file] : variants) {
    const std::string stem = fs::path(file).stem().string();
    if (texture_variant.empty() || name == texture_variant || stem == texture_variant) {
      texture_file = file;
      break;
    }
  }
  if (!texture_variant.empty() && texture_file.empty()) {
    std::string known;
    for (const auto& v : variants) known += " " + v.first;
    throw_error(path.string(), ": no texture variant '", texture_variant, "' (known:", known.empty() ? " none" : known, ")");
  }
  if (!texture_file.empty()) {
    const cv::Mat rgba = read_dds(texture_path(cache, texture_file));
    cv::cvtColor(rgba, rig.texture, cv::COLOR_RGBA2RGB);
  } else {
    rig.uvs.clear();
    rig.colors.assign(size_t(V) * 3, 128);
  }

  // The horse's head is at -z: turn 180 degrees about y when the head bone is behind the tail.
  const int head = skeleton.find("head");
  int tail = -1;
  for (size_t b = 0; b < skeleton.bone_names.size() && tail < 0; ++b)
    if (skeleton.bone_names[b].find("tail") != std::string::npos) tail = int(b);
  if (head >= 0 && tail >= 0 && rig.bone_rest[head].t[2] < rig.bone_rest[tail].t[2])
    rig.canonical_rotation = {-1, 0, 0, 0, 1, 0, 0, 0, -1};
  place_zeroad_keypoints(rig);
  rig.fit_canonical_frame();
  rig.validate();
  return rig;
}

MotionClip load_zeroad_clip(const fs::path& cache, const std::string& clip, const AnimalRig& rig) {
  const fs::path path = cache / "art/animation/quadraped" / (clip + kClipSuffix);
  std::error_code ec;
  PONY_CHECK(fs::exists(path, ec), path.string(), ": no such 0 A.D. clip");
  const PsaAnimation anim = read_psa(path);
  PONY_CHECK(anim.num_bones == rig.num_bones(), path.string(), ": clip has ", anim.num_bones, " bones but rig '", rig.name,
             "' has ", rig.num_bones());
  PONY_CHECK(anim.num_frames >= 1, path.string(), ": clip has no frames");
  MotionClip out;
  out.name = clip;
  out.frame_ms = anim.frame_ms;
  out.num_frames = anim.num_frames;
  out.num_bones = anim.num_bones;
  out.states.reserve(anim.states.size());
  for (const RigidTransform& s : anim.states) out.states.push_back(unmirror(s));
  return out;
}

}  // namespace pony::data
