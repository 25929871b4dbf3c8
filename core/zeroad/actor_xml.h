// actor_xml.h: 0 A.D. actor files (art/actors/**.xml) and the variant files they reference
// (art/variants/**.xml). An actor is a list of groups; one variant is chosen per group and their
// contents combine. A variant may name a file (<variant file="quadraped/horse/brown.xml">,
// relative to art/variants/) whose contents it inherits and overrides, recursively.
// Paths are as the files hold them: meshes "skeletal/horse.dae" (-> art/meshes/<m>.cached.pmd),
// textures "skeletal/horse_brown.png" (-> art/textures/skins/<t>.cached.dds), animations
// "quadraped/horse_walk.dae" (-> art/animation/<a>.cached.psa).
#pragma once
#include <filesystem>
#include <string>
#include <utility>
#include <vector>

namespace pony::data {

struct ZeroAdAnimationRef {
  std::string name, file, id;
  double speed = 0;
};

struct ZeroAdVariant {
  std::string name, file;
  double frequency = 0;
  std::string mesh;
  std::vector<std::pair<std::string, std::string>> textures;  // (name, file), e.g. ("baseTex", ...)
  std::vector<ZeroAdAnimationRef> animations;
  std::string texture(const std::string& texture_name) const;  // file or ""
};

struct ZeroAdActor {
  std::vector<std::vector<ZeroAdVariant>> groups;
  std::string material;
  // The first mesh any variant names ("" when none).
  std::string mesh() const;
};

// Throws pony::Error naming the file for malformed XML or a missing <actor> / <variant> root.
ZeroAdActor parse_actor_xml(const std::string& text, const std::string& label);
ZeroAdActor read_actor_xml(const std::filesystem::path& path);
ZeroAdVariant parse_variant_xml(const std::string& text, const std::string& label);

// Resolves `variant`'s file chain under art_dir/variants (inherited contents first, the variant's
// own on top; textures and animations are merged by name). Missing files throw naming the path;
// chains deeper than 16 throw (cycles).
ZeroAdVariant resolve_variant(const std::filesystem::path& art_dir, const ZeroAdVariant& variant);
// Every group's variants resolved.
ZeroAdActor resolve_actor(const std::filesystem::path& art_dir, const ZeroAdActor& actor);

}  // namespace pony::data
