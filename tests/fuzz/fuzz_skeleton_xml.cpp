// fuzz_skeleton_xml.cpp: fuzz target for the 0 A.D. skeleton XML parser (parse_skeleton_xml on a
// string). On success every standard skeleton lists parents before children (parent < index),
// names are non-empty and unique, and find() agrees with the order. pony::Error is the only
// acceptable failure; deep nesting must not overflow the stack. Built plain (CTest driver) or with
// -DPONY_LIBFUZZER; see fuzz_common.h.
#include <set>

#include "autodiff/error.h"
#include "core/zeroad/skeleton_xml.h"
#include "fuzz_common.h"

using pony::fuzz::violated;

namespace {

bool fuzz_one(const uint8_t* data, size_t size) {
  try {
    const auto file = pony::data::parse_skeleton_xml(std::string(reinterpret_cast<const char*>(data), size), "fuzz.xml");
    for (const auto& s : file.standard) {
      if (s.bone_names.size() != s.bone_parent.size()) violated("fuzz_skeleton_xml", "names and parents differ in size");
      std::set<std::string> seen;
      for (size_t i = 0; i < s.bone_names.size(); ++i) {
        if (s.bone_names[i].empty()) violated("fuzz_skeleton_xml", "empty bone name");
        if (!seen.insert(s.bone_names[i]).second) violated("fuzz_skeleton_xml", "repeated bone name");
        if (s.bone_parent[i] < -1 || s.bone_parent[i] >= int(i)) violated("fuzz_skeleton_xml", "parent not before child");
        if (s.find(s.bone_names[i]) != int(i)) violated("fuzz_skeleton_xml", "find disagrees");
      }
    }
    return true;
  } catch (const pony::Error&) {
    return false;
  }
}

}  // namespace

PONY_FUZZ_LIBFUZZER_ENTRY(fuzz_one)

#ifndef PONY_LIBFUZZER
namespace {

std::vector<pony::fuzz::Bytes> seeds() {
  using pony::fuzz::bytes_of;
  std::string deep = "<skeletons><standard_skeleton id=\"deep\">";
  for (int i = 0; i < 40; ++i) deep += "<bone name=\"b" + std::to_string(i) + "\">";
  for (int i = 0; i < 40; ++i) deep += "</bone>";
  deep += "</standard_skeleton></skeletons>";
  return {bytes_of(R"(<?xml version="1.0" encoding="utf-8"?>
<skeletons>
  <standard_skeleton title="T" id="Quad">
    <bone name="root"><bone name="spine"><bone name="head"/></bone><bone name="tail"/></bone>
  </standard_skeleton>
  <skeleton title="Export" target="Quad">
    <identity><root>Root</root></identity>
    <bone name="Root"><target>root</target>
      <bone name="Spine"><target>spine</target><bone name="Head"><target>head</target></bone></bone>
    </bone>
  </skeleton>
</skeletons>)"),
          bytes_of(R"(<skeletons><standard_skeleton id="a"><bone name="x"/></standard_skeleton>)"
                   R"(<standard_skeleton id="b"><bone name="x"><bone name="y"/></bone><bone name="z"/></standard_skeleton></skeletons>)"),
          bytes_of("<skeletons/>"), bytes_of(deep)};
}

}  // namespace

int main(int argc, char** argv) {
  return pony::fuzz::fuzz_main(argc, argv,
                               {"fuzz_skeleton_xml", ".xml", fuzz_one, seeds,
                                {"<bone name=\"", "</bone>", "<bone>", "<target>", "</target>", "<skeleton target=\"",
                                 "<standard_skeleton id=\"", "</standard_skeleton>", "<!--", "-->", "&amp;", "&#0;",
                                 "<![CDATA[", "]]>", "<?xml", "\"/>"}});
}
#endif
