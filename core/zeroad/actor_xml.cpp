// actor_xml.cpp: the actor and variant reader of actor_xml.h (tinyxml2).
#include "core/zeroad/actor_xml.h"

#include <cstdlib>
#include <fstream>
#include <sstream>

#include <tinyxml2.h>

#include "autodiff/error.h"

namespace pony::data {
namespace {

using tinyxml2::XMLElement;

std::string attr(const XMLElement* e, const char* name) {
  const char* v = e->Attribute(name);
  return v ? v : "";
}

std::string read_text(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  PONY_CHECK(in, path.string(), ": cannot open for reading");
  std::ostringstream text;
  text << in.rdbuf();
  return text.str();
}

ZeroAdVariant variant_from(const XMLElement* e) {
  ZeroAdVariant v;
  v.name = attr(e, "name");
  v.file = attr(e, "file");
  v.frequency = std::atof(attr(e, "frequency").c_str());
  if (const XMLElement* mesh = e->FirstChildElement("mesh"); mesh && mesh->GetText()) v.mesh = mesh->GetText();
  if (const XMLElement* textures = e->FirstChildElement("textures"))
    for (const XMLElement* t = textures->FirstChildElement("texture"); t; t = t->NextSiblingElement("texture"))
      v.textures.emplace_back(attr(t, "name"), attr(t, "file"));
  if (const XMLElement* anims = e->FirstChildElement("animations"))
    for (const XMLElement* a = anims->FirstChildElement("animation"); a; a = a->NextSiblingElement("animation"))
      v.animations.push_back({attr(a, "name"), attr(a, "file"), attr(a, "id"), std::atof(attr(a, "speed").c_str())});
  return v;
}

void parse_doc(tinyxml2::XMLDocument& doc, const std::string& text, const std::string& label) {
  const tinyxml2::XMLError err = doc.Parse(text.data(), text.size());
  PONY_CHECK(err == tinyxml2::XML_SUCCESS, label, ": malformed XML (", doc.ErrorStr(), ")");
}

// `top` overrides `base`: its scalar fields when set, its textures/animations by name.
ZeroAdVariant merge(ZeroAdVariant base, const ZeroAdVariant& top) {
  if (!top.name.empty()) base.name = top.name;
  base.file = top.file;
  if (top.frequency != 0) base.frequency = top.frequency;
  if (!top.mesh.empty()) base.mesh = top.mesh;
  for (const auto& [name, file] : top.textures) {
    bool replaced = false;
    for (auto& t : base.textures)
      if (t.first == name) t.second = file, replaced = true;
    if (!replaced) base.textures.emplace_back(name, file);
  }
  for (const ZeroAdAnimationRef& a : top.animations) base.animations.push_back(a);
  return base;
}

ZeroAdVariant resolve(const std::filesystem::path& art_dir, const ZeroAdVariant& variant, int depth) {
  if (variant.file.empty()) return variant;
  const std::filesystem::path path = art_dir / "variants" / variant.file;
  PONY_CHECK(depth < 16, path.string(), ": variant files nest deeper than 16 (a cycle?)");
  const ZeroAdVariant inherited = resolve(art_dir, parse_variant_xml(read_text(path), path.string()), depth + 1);
  return merge(inherited, variant);
}

}  // namespace

std::string ZeroAdVariant::texture(const std::string& texture_name) const {
  for (const auto& [name, file] : textures)
    if (name == texture_name) return file;
  return "";
}

std::string ZeroAdActor::mesh() const {
  for (const auto& group : groups)
    for (const ZeroAdVariant& v : group)
      if (!v.mesh.empty()) return v.mesh;
  return "";
}

ZeroAdActor parse_actor_xml(const std::string& text, const std::string& label) {
  tinyxml2::XMLDocument doc;
  parse_doc(doc, text, label);
  const XMLElement* root = doc.FirstChildElement("actor");
  PONY_CHECK(root, label, ": no <actor> root element");
  ZeroAdActor actor;
  for (const XMLElement* g = root->FirstChildElement("group"); g; g = g->NextSiblingElement("group")) {
    std::vector<ZeroAdVariant> group;
    for (const XMLElement* v = g->FirstChildElement("variant"); v; v = v->NextSiblingElement("variant"))
      group.push_back(variant_from(v));
    actor.groups.push_back(std::move(group));
  }
  if (const XMLElement* m = root->FirstChildElement("material"); m && m->GetText()) actor.material = m->GetText();
  return actor;
}

ZeroAdActor read_actor_xml(const std::filesystem::path& path) { return parse_actor_xml(read_text(path), path.string()); }

ZeroAdVariant parse_variant_xml(const std::string& text, const std::string& label) {
  tinyxml2::XMLDocument doc;
  parse_doc(doc, text, label);
  const XMLElement* root = doc.FirstChildElement("variant");
  PONY_CHECK(root, label, ": no <variant> root element");
  return variant_from(root);
}

ZeroAdVariant resolve_variant(const std::filesystem::path& art_dir, const ZeroAdVariant& variant) {
  return resolve(art_dir, variant, 0);
}

ZeroAdActor resolve_actor(const std::filesystem::path& art_dir, const ZeroAdActor& actor) {
  ZeroAdActor out = actor;
  for (auto& group : out.groups)
    for (ZeroAdVariant& v : group) v = resolve_variant(art_dir, v);
  return out;
}

}  // namespace pony::data
