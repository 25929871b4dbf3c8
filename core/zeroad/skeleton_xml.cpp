// skeleton_xml.cpp: the skeleton-file reader of skeleton_xml.h (tinyxml2).
#include "core/zeroad/skeleton_xml.h"

#include <fstream>
#include <sstream>

#include <tinyxml2.h>

#include "autodiff/error.h"

namespace pony::data {
namespace {

using tinyxml2::XMLElement;

void add_bones(const XMLElement* parent_element, int parent, ZeroAdSkeleton& skeleton, const std::string& label) {
  for (const XMLElement* bone = parent_element->FirstChildElement("bone"); bone; bone = bone->NextSiblingElement("bone")) {
    const char* name = bone->Attribute("name");
    PONY_CHECK(name && *name, label, ": <bone> without a name in standard skeleton '", skeleton.id, "' (line ",
               bone->GetLineNum(), ")");
    PONY_CHECK(skeleton.find(name) < 0, label, ": bone '", name, "' appears twice in standard skeleton '", skeleton.id,
               "' (line ", bone->GetLineNum(), ")");
    const int index = int(skeleton.bone_names.size());
    skeleton.bone_names.push_back(name);
    skeleton.bone_parent.push_back(parent);
    add_bones(bone, index, skeleton, label);
  }
}

// Exporter skeletons put <target> beside or inside <bone>; the horse file even closes some bones
// before their <target>, so a bone takes the first <target> child it has.
void add_mapping(const XMLElement* parent_element, std::map<std::string, std::string>& mapping) {
  for (const XMLElement* bone = parent_element->FirstChildElement("bone"); bone; bone = bone->NextSiblingElement("bone")) {
    const char* name = bone->Attribute("name");
    const XMLElement* target = bone->FirstChildElement("target");
    if (name && target && target->GetText()) mapping[name] = target->GetText();
    add_mapping(bone, mapping);
  }
}

}  // namespace

int ZeroAdSkeleton::find(const std::string& name) const {
  for (size_t i = 0; i < bone_names.size(); ++i)
    if (bone_names[i] == name) return int(i);
  return -1;
}

ZeroAdSkeletonFile parse_skeleton_xml(const std::string& text, const std::string& label) {
  tinyxml2::XMLDocument doc;
  const tinyxml2::XMLError err = doc.Parse(text.data(), text.size());
  PONY_CHECK(err == tinyxml2::XML_SUCCESS, label, ": malformed XML (", doc.ErrorStr(), ")");
  const XMLElement* root = doc.FirstChildElement("skeletons");
  PONY_CHECK(root, label, ": no <skeletons> root element");
  ZeroAdSkeletonFile file;
  for (const XMLElement* s = root->FirstChildElement("standard_skeleton"); s; s = s->NextSiblingElement("standard_skeleton")) {
    ZeroAdSkeleton skeleton;
    skeleton.id = s->Attribute("id") ? s->Attribute("id") : "";
    skeleton.title = s->Attribute("title") ? s->Attribute("title") : "";
    add_bones(s, -1, skeleton, label);
    PONY_CHECK(!skeleton.bone_names.empty(), label, ": standard skeleton '", skeleton.id, "' has no bones");
    file.standard.push_back(std::move(skeleton));
  }
  for (const XMLElement* s = root->FirstChildElement("skeleton"); s; s = s->NextSiblingElement("skeleton")) {
    const char* target = s->Attribute("target");
    if (!target) continue;
    add_mapping(s, file.mappings[target]);
  }
  return file;
}

ZeroAdSkeletonFile read_skeleton_xml(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  PONY_CHECK(in, path.string(), ": cannot open for reading");
  std::ostringstream text;
  text << in.rdbuf();
  return parse_skeleton_xml(text.str(), path.string());
}

}  // namespace pony::data
