// skeleton_xml.h: 0 A.D. skeleton files (art/skeletons/*.xml). A file holds one or more
// <standard_skeleton id=...> trees of <bone name=...> and <skeleton target=...> sections that map
// an exporter's bone names (<bone name=...><target>standard name</target>) onto a standard
// skeleton. PMD and PSA bone indices are the standard skeleton's bones in depth-first pre-order
// (the order of the file), so parents always come before children.
#pragma once
#include <filesystem>
#include <map>
#include <string>
#include <vector>

namespace pony::data {

struct ZeroAdSkeleton {
  std::string id;                   // <standard_skeleton id>
  std::string title;
  std::vector<std::string> bone_names;
  std::vector<int> bone_parent;     // -1 for the root(s)
  int find(const std::string& name) const;  // index or -1
};

struct ZeroAdSkeletonFile {
  std::vector<ZeroAdSkeleton> standard;
  // target id -> (exporter bone name -> standard bone name).
  std::map<std::string, std::map<std::string, std::string>> mappings;
};

// Throws pony::Error naming the file for malformed XML, a file without <skeletons>, a bone without
// a name, or a repeated bone name within one standard skeleton.
ZeroAdSkeletonFile parse_skeleton_xml(const std::string& text, const std::string& label);
ZeroAdSkeletonFile read_skeleton_xml(const std::filesystem::path& path);

}  // namespace pony::data
