// zeroad_animal.h: 0 A.D. animals (Debian's 0ad-data, CC-BY-SA 3.0, (c) Wildfire Games) as
// AnimalRigs and MotionClips, read from the cache that scripts/fetch-0ad fills:
// $PONY_CACHE/0ad (default ~/.cache/ponymation/0ad) holding the archive's art/ paths.
// Asset names are mesh names without the suffix (e.g. "horse", "horse_barb"); clip names are
// PSA names without the suffix (e.g. "horse_walk").
//
// 0 A.D.'s converter stores art in a mirrored (left-handed) frame: read as right-handed, every
// face winds clockwise about its outward normal and the "l_" bones sit on the animal's right. The
// loaders undo the mirror (x -> -x for positions, bone translations and rotations, both rest and
// clip states), so rigs are the artist's animal, faces wind counter-clockwise outward, and "l_"
// bones are on the left. UVs: v = 1 - v_file, so that v runs down from the top of the texture.
// The horse then faces -z; canonical_rotation turns it 180 degrees about y (z toward the head,
// the animal's left at canonical +x).
#pragma once
#include <filesystem>
#include <string>
#include <utility>
#include <vector>

#include "core/data/animal_rig.h"

namespace pony::data {

// $PONY_CACHE/0ad, or ~/.cache/ponymation/0ad.
std::filesystem::path zeroad_cache_dir();
// True when the cache holds at least the horse mesh, skeleton and walk clip.
bool zeroad_cache_ready(const std::filesystem::path& cache);

// The licence and attribution every dataset made from these assets must carry.
extern const char* const kZeroAdLicence;      // "CC-BY-SA 3.0"
extern const char* const kZeroAdAttribution;  // "0 A.D. art (c) Wildfire Games, ..."

// Assets of a species present in the cache, sorted (e.g. "horse" -> horse, horse_barb, ...).
std::vector<std::string> zeroad_assets(const std::filesystem::path& cache, const std::string& species);
// Clips usable by an asset (same skeleton), sorted by name.
std::vector<std::string> zeroad_clips(const std::filesystem::path& cache, const std::string& asset);

// The rig: mesh, texture (BC3 decoded; `texture_variant` empty = the actor's first variant),
// skeleton with bone names, skin, the 17 keypoints, canonical frame with z toward the head.
AnimalRig load_zeroad_animal(const std::filesystem::path& cache, const std::string& asset,
                             const std::string& texture_variant = "");
// Texture variants usable by an asset: the baseTex of the fauna actors that use its mesh, or, when
// none does (horse_barb), of all the species' fauna actors (a species' meshes share one skin
// atlas). (variant name, texture file under art/textures/skins/, e.g. "skeletal/horse_brown.png"),
// in actor order, without repeated textures.
std::vector<std::pair<std::string, std::string>> zeroad_texture_variants(const std::filesystem::path& cache,
                                                                         const std::string& asset);
// A clip for that rig (bone count must match; throws naming the file otherwise).
MotionClip load_zeroad_clip(const std::filesystem::path& cache, const std::string& clip, const AnimalRig& rig);

}  // namespace pony::data
