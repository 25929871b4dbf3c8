// asset_source.h: where `pony synth` gets its animals and clips: procedural quadrupeds
// (procedural_animal.h, gaits.h) or 0 A.D. animals from the local cache (core/zeroad).
//
// Procedural asset specs: one integer N means N animals (train seeds 1..N, test seeds
// 100001..100000+N, so held-out animals never share a seed with training ones); a list of two or
// more integers, or names "procedural_<seed>", gives the seeds. 0 A.D. specs are asset names
// (zeroad_assets), default every asset of the species, minus the held-out test assets.
// Clip requests are gait names; for 0 A.D. a request r matches a clip named r, or one whose name
// holds "_r" (e.g. "walk" -> "horse_walk", "horse_walk_fast").
//
// Ground speed (model units per second): the root speed at which a clip's planted paws do not
// slide. Procedural gaits know theirs (gait_info, "gait"); 0 A.D. clips step on the spot, so it
// is estimated from the paws (clip_speed.h, "paws"), and only when that fails taken from the
// gait_speed table in body lengths per second ("table").
// Texture variants: 0 A.D. assets have several coats (zeroad_texture_variants); procedural ones
// one, already varied by the seed.
#pragma once
#include <cstdint>
#include <filesystem>
#include <memory>
#include <string>
#include <opencv2/core.hpp>
#include <vector>

#include "core/data/animal_rig.h"

namespace pony::data {

struct GroundSpeed {
  double speed = 0;  // model units per second
  std::string from;  // "gait", "paws" or "table"
};

struct AssetRef {
  std::string name;   // the rig's name
  uint64_t seed = 0;  // procedural seed (0 for 0 A.D.)
};

class AssetSource {
 public:
  virtual ~AssetSource() = default;
  virtual std::string source() const = 0;  // "procedural" or "0ad"
  virtual AnimalRig load(const AssetRef& asset) const = 0;
  // The clips of `asset` that match the requests, sorted; throws when none does.
  virtual std::vector<std::string> clips(const AssetRef& asset, const std::vector<std::string>& requested) const = 0;
  virtual MotionClip clip(const AnimalRig& rig, const AssetRef& asset, const std::string& name, uint64_t seed) const = 0;
  // The ground speed of clip(rig, asset, name, seed), which is `clip`.
  virtual GroundSpeed ground_speed(const AnimalRig& rig, const AssetRef& asset, const std::string& name, uint64_t seed,
                                   const MotionClip& clip) const = 0;
  // Names of the asset's texture variants, in a fixed order; empty when it has only its own.
  virtual std::vector<std::string> texture_variants(const AssetRef& asset) const = 0;
  // The texture (CV_8UC3 RGB) of a variant named by texture_variants, for the rig's uvs.
  virtual cv::Mat texture(const AssetRef& asset, const std::string& variant) const = 0;
};

std::unique_ptr<AssetSource> make_procedural_source(const std::string& species);
// Throws when the 0 A.D. cache is not ready.
std::unique_ptr<AssetSource> make_zeroad_source(const std::filesystem::path& cache);

// Resolves train and test asset specs (see above); with an empty test spec and want_test, the
// defaults are 2 new procedural animals, or the species' last 0 A.D. asset when it has two or more
// and no training list was given (else the test split reuses the training assets). Throws pony::Error for bad specs, unknown
// names, or a test asset that is also a training asset.
void resolve_procedural_assets(const std::vector<std::string>& train_spec, const std::vector<std::string>& test_spec,
                               bool want_test, std::vector<AssetRef>& train, std::vector<AssetRef>& test);
void resolve_zeroad_assets(const std::filesystem::path& cache, const std::string& species,
                           const std::vector<std::string>& train_spec, const std::vector<std::string>& test_spec,
                           bool want_test, std::vector<AssetRef>& train, std::vector<AssetRef>& test);

// The clips requested by default: the procedural gaits; for 0 A.D. walk, trot, gallop, idle.
std::vector<std::string> default_clips(const std::string& source);

}  // namespace pony::data
