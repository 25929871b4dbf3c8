// test_xml_readers.cpp: skeleton and actor/variant XML on small documents written by the test.
#include <gtest/gtest.h>

#include <fstream>

#include "autodiff/error.h"
#include "core/zeroad/actor_xml.h"
#include "core/zeroad/skeleton_xml.h"

namespace pony::data {
namespace {

namespace fs = std::filesystem;

TEST(SkeletonXml, StandardBonesInPreOrderAndTargetMapping) {
  const std::string text = R"(<skeletons>
  <standard_skeleton title="T" id="Quad">
    <bone name="root"><bone name="spine"><bone name="head"/></bone><bone name="tail"/></bone>
  </standard_skeleton>
  <skeleton title="Export" target="Quad">
    <bone name="Root"><target>root</target>
      <bone name="Spine"><target>spine</target><bone name="Head"><target>head</target></bone></bone>
    </bone>
  </skeleton>
</skeletons>)";
  const ZeroAdSkeletonFile file = parse_skeleton_xml(text, "quad.xml");
  ASSERT_EQ(file.standard.size(), 1u);
  const ZeroAdSkeleton& s = file.standard[0];
  EXPECT_EQ(s.id, "Quad");
  EXPECT_EQ(s.bone_names, (std::vector<std::string>{"root", "spine", "head", "tail"}));
  EXPECT_EQ(s.bone_parent, (std::vector<int>{-1, 0, 1, 0}));
  EXPECT_EQ(s.find("tail"), 3);
  EXPECT_EQ(s.find("nope"), -1);
  ASSERT_EQ(file.mappings.count("Quad"), 1u);
  EXPECT_EQ(file.mappings.at("Quad").at("Head"), "head");
  EXPECT_EQ(file.mappings.at("Quad").size(), 3u);
}

TEST(SkeletonXml, MalformedOrDuplicateThrowsNamingFile) {
  EXPECT_THROW(parse_skeleton_xml("<skeletons><standard_skeleton>", "broken.xml"), pony::Error);
  try {
    parse_skeleton_xml(R"(<skeletons><standard_skeleton id="a"><bone name="x"><bone name="x"/></bone></standard_skeleton></skeletons>)",
                       "dup.xml");
    FAIL() << "duplicate bone accepted";
  } catch (const pony::Error& e) {
    EXPECT_NE(std::string(e.what()).find("dup.xml"), std::string::npos);
    EXPECT_NE(std::string(e.what()).find("'x'"), std::string::npos);
  }
  EXPECT_THROW(parse_skeleton_xml("<other/>", "other.xml"), pony::Error);
}

TEST(ActorXml, VariantFilesAreInheritedAndOverridden) {
  const fs::path art = fs::path(testing::TempDir()) / "zeroad_actor_test" / "art";
  fs::create_directories(art / "variants/quadraped/horse");
  std::ofstream(art / "variants/quadraped/horse/base.xml")
      << R"(<variant name="base"><textures><texture file="skeletal/horse_norm.png" name="normTex"/>
            <texture file="skeletal/old.png" name="baseTex"/></textures></variant>)";
  std::ofstream(art / "variants/quadraped/horse/brown.xml")
      << R"(<variant file="quadraped/horse/base.xml" name="brown"><textures>
            <texture file="skeletal/horse_brown.png" name="baseTex"/></textures></variant>)";
  const ZeroAdActor actor = parse_actor_xml(R"(<actor version="1"><group><variant><mesh>skeletal/horse_celtic.dae</mesh></variant></group>
    <group><variant file="quadraped/horse/brown.xml" frequency="1" name="brown"/></group>
    <group><variant name="Base"><animations><animation file="quadraped/horse_walk.dae" name="Walk" speed="25"/></animations></variant></group>
    <material>m.xml</material></actor>)",
                                            "horse.xml");
  EXPECT_EQ(actor.mesh(), "skeletal/horse_celtic.dae");
  EXPECT_EQ(actor.material, "m.xml");
  ASSERT_EQ(actor.groups.size(), 3u);
  EXPECT_EQ(actor.groups[1][0].texture("baseTex"), "");  // not resolved yet
  const ZeroAdActor resolved = resolve_actor(art, actor);
  const ZeroAdVariant& brown = resolved.groups[1][0];
  EXPECT_EQ(brown.name, "brown");
  EXPECT_EQ(brown.texture("baseTex"), "skeletal/horse_brown.png");
  EXPECT_EQ(brown.texture("normTex"), "skeletal/horse_norm.png");
  ASSERT_EQ(resolved.groups[2][0].animations.size(), 1u);
  EXPECT_EQ(resolved.groups[2][0].animations[0].file, "quadraped/horse_walk.dae");
  EXPECT_EQ(resolved.groups[2][0].animations[0].speed, 25);

  ZeroAdVariant missing;
  missing.file = "quadraped/horse/none.xml";
  try {
    resolve_variant(art, missing);
    FAIL() << "missing variant file accepted";
  } catch (const pony::Error& e) {
    EXPECT_NE(std::string(e.what()).find("none.xml"), std::string::npos);
  }
  std::ofstream(art / "variants/loop.xml") << R"(<variant file="loop.xml" name="loop"/>)";
  ZeroAdVariant loop;
  loop.file = "loop.xml";
  EXPECT_THROW(resolve_variant(art, loop), pony::Error);
  fs::remove_all(art.parent_path());
}

}  // namespace
}  // namespace pony::data
