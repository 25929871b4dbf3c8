// fuzz_actor_xml.cpp: fuzz target for the 0 A.D. actor and variant XML parsers (parse_actor_xml,
// and parse_variant_xml on the same text). pony::Error is the only acceptable failure; deep
// nesting must not overflow the stack. On success the accessors must work on the result.
// Built plain (CTest driver) or with -DPONY_LIBFUZZER; see fuzz_common.h.
#include "autodiff/error.h"
#include "core/zeroad/actor_xml.h"
#include "fuzz_common.h"

namespace {

bool fuzz_one(const uint8_t* data, size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  bool accepted = false;
  try {
    const auto actor = pony::data::parse_actor_xml(text, "fuzz_actor.xml");
    volatile size_t sink = actor.mesh().size();
    for (const auto& g : actor.groups)
      for (const auto& v : g) sink = sink + v.texture("baseTex").size() + v.animations.size();
    (void)sink;
    accepted = true;
  } catch (const pony::Error&) {
  }
  try {
    const auto v = pony::data::parse_variant_xml(text, "fuzz_variant.xml");
    volatile size_t sink = v.texture("baseTex").size() + v.mesh.size();
    (void)sink;
    accepted = true;
  } catch (const pony::Error&) {
  }
  return accepted;
}

}  // namespace

PONY_FUZZ_LIBFUZZER_ENTRY(fuzz_one)

#ifndef PONY_LIBFUZZER
namespace {

std::vector<pony::fuzz::Bytes> seeds() {
  using pony::fuzz::bytes_of;
  return {bytes_of(R"(<?xml version="1.0" encoding="utf-8"?>
<actor version="1">
  <castshadow/>
  <group><variant frequency="1" name="Base"><mesh>skeletal/horse_celtic.dae</mesh>
    <textures><texture file="skeletal/horse_brown.png" name="baseTex"/></textures></variant></group>
  <group><variant file="quadraped/horse/brown.xml" frequency="1.5" name="brown"/>
         <variant name="b2" frequency="0"/></group>
  <group><variant name="Idle"><animations>
    <animation file="quadraped/horse_walk.dae" name="Walk" speed="25" id="w1"/>
    <animation file="quadraped/horse_idle.dae" name="Idle" speed="1.5"/></animations></variant></group>
  <material>player_trans_spec.xml</material>
</actor>)"),
          bytes_of(R"(<variant file="quadraped/horse/base.xml" name="brown"><textures>
  <texture file="skeletal/horse_brown.png" name="baseTex"/><texture file="n.png" name="normTex"/></textures>
  <mesh>skeletal/m.dae</mesh></variant>)"),
          bytes_of(R"(<actor version="1"><group/></actor>)")};
}

}  // namespace

int main(int argc, char** argv) {
  return pony::fuzz::fuzz_main(
      argc, argv,
      {"fuzz_actor_xml", ".xml", fuzz_one, seeds,
       {"<variant name=\"", "</variant>", "<group>", "</group>", " frequency=\"", " speed=\"", " file=\"",
        "<animation ", "<texture ", "<mesh>", "</mesh>", "<!--", "-->", "&amp;", "&#0;", "\"/>", "<actor>"}});
}
#endif
