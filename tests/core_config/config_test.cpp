// config_test.cpp: presets parse and keep the reference numbers, user files lay over presets,
// unknown keys and wrong types are errors naming the full field path, and to_json round-trips.
#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <string>

#include <nlohmann/json.hpp>

#include "autodiff/error.h"
#include "core/config/json_integer.h"
#include "core/config/run_config.h"

namespace pc = pony::config;

namespace {
std::string error_of(const std::string& json) {
  try {
    pc::apply_json(pc::RunConfig{}, json, "user.json");
  } catch (const pony::Error& e) {
    return e.what();
  }
  return "";
}
}  // namespace

TEST(RunConfig, PaperPresetIsTheReference) {
  const auto c = pc::preset_config("paper");
  EXPECT_EQ(c.sdf.grid_res, 256);
  EXPECT_EQ(c.sdf.grid_res_coarse, 128);
  EXPECT_EQ(c.sdf.width, 256);
  EXPECT_EQ(c.texture.layers, 8);
  EXPECT_EQ(c.feature_field.symmetric, false);
  EXPECT_DOUBLE_EQ(c.loss.mask_inv_dt, 100);
  EXPECT_DOUBLE_EQ(c.loss.eikonal, 0.01);
  EXPECT_DOUBLE_EQ(c.train.pretrain.lr, 1e-4);
  EXPECT_EQ(c.train.pretrain.iterations, 140000);
  EXPECT_EQ(c.train.stage1.frames, 10);
  EXPECT_EQ(c.train.stage2.batch, 20);
  EXPECT_EQ(c.schedule.deform_iter, 90000);
  EXPECT_EQ(c.preset, "paper");
}

TEST(RunConfig, EveryPresetLoadsAndValidates) {
  for (const auto& name : pc::preset_names()) {
    const auto c = pc::preset_config(name);
    EXPECT_EQ(c.preset, name);
    EXPECT_NO_THROW(pc::validate(c)) << name;
  }
  const auto tiny = pc::preset_config("tiny");
  const auto cpu = pc::preset_config("cpu");
  EXPECT_LT(tiny.sdf.grid_res, cpu.sdf.grid_res);
  EXPECT_LT(cpu.sdf.grid_res, pc::preset_config("paper").sdf.grid_res);
  EXPECT_LT(tiny.train.pretrain.iterations, cpu.train.pretrain.iterations);
  // Only the named fields change: the cpu preset keeps the reference loss weights.
  EXPECT_DOUBLE_EQ(cpu.loss.mask, 10);
  EXPECT_DOUBLE_EQ(cpu.loss.feature, 10);
  // The mirror-equivariant pose head is ours, not the reference's: on for cpu only.
  EXPECT_TRUE(cpu.pose.mirror_equivariant);
  EXPECT_FALSE(pc::preset_config("paper").pose.mirror_equivariant);
  EXPECT_FALSE(tiny.pose.mirror_equivariant);
}

TEST(RunConfig, UnknownPresetListsTheKnownOnes) {
  try {
    pc::preset_config("huge");
    FAIL() << "no error";
  } catch (const pony::Error& e) {
    EXPECT_NE(std::string(e.what()).find("tiny"), std::string::npos) << e.what();
  }
}

TEST(RunConfig, UserFileLaysOverAPreset) {
  const auto c = pc::apply_json(pc::RunConfig{}, R"({"preset": "tiny", "sdf": {"width": 48}, "train": {"seed": 7}})",
                                "user.json");
  EXPECT_EQ(c.sdf.width, 48);
  EXPECT_EQ(c.sdf.grid_res, pc::preset_config("tiny").sdf.grid_res);
  EXPECT_EQ(c.train.seed, 7u);
  EXPECT_EQ(c.preset, "tiny");
}

TEST(RunConfig, UnknownKeysNameTheFullPath) {
  const auto top = error_of(R"({"sdff": {}})");
  EXPECT_NE(top.find("user.json"), std::string::npos) << top;
  EXPECT_NE(top.find("unknown field 'sdff'"), std::string::npos) << top;
  const auto nested = error_of(R"({"train": {"stage1": {"itrations": 5}}})");
  EXPECT_NE(nested.find("unknown field 'train.stage1.itrations'"), std::string::npos) << nested;
  EXPECT_EQ(error_of(R"({"//": "a comment", "sdf": {"// why": "comments are allowed"}})"), "");
}

TEST(RunConfig, WrongTypesAndBadValuesNameTheField) {
  const auto type = error_of(R"({"sdf": {"grid_res": "big"}})");
  EXPECT_NE(type.find("'sdf.grid_res'"), std::string::npos) << type;
  const auto object = error_of(R"({"sdf": 3})");
  EXPECT_NE(object.find("'sdf'"), std::string::npos) << object;
  const auto value = error_of(R"({"train": {"stage1": {"trainable": "legs"}}})");
  EXPECT_NE(value.find("train.stage1.trainable"), std::string::npos) << value;
  const auto odd = error_of(R"({"sdf": {"grid_res": 33}})");
  EXPECT_NE(odd.find("grid_res"), std::string::npos) << odd;
  EXPECT_NE(error_of("{not json"), "");
  EXPECT_NE(error_of("[1, 2]"), "");
  // Integers are never truncated, wrapped or cast from an overflowing float.
  for (const char* v : {"64.5", "1e300", "4294967360", "-1e300"}) {
    const auto e = error_of(std::string(R"({"sdf": {"grid_res": )") + v + "}}");
    EXPECT_NE(e.find("'sdf.grid_res' must be an integer in ["), std::string::npos) << v << ": " << e;
  }
  // ... also inside arrays (the fuzzer's 1e23 in skeleton.legs_to_body), and arrays have their size.
  const auto in_array = error_of(R"({"skeleton": {"legs_to_body": [2, 7, 1e23, 2]}})");
  EXPECT_NE(in_array.find("'skeleton.legs_to_body[2]' must be an integer in ["), std::string::npos) << in_array;
  const auto short_array = error_of(R"({"skeleton": {"legs_to_body": [2, 7, 7]}})");
  EXPECT_NE(short_array.find("'skeleton.legs_to_body' must be an array of 4 values"), std::string::npos)
      << short_array;
  const auto real_in_array = error_of(R"({"pose": {"translation_limit": [0.1, true, 0.3]}})");
  EXPECT_NE(real_in_array.find("'pose.translation_limit[1]' must be a number"), std::string::npos) << real_in_array;
  const auto c = pc::apply_json(pc::RunConfig{}, R"({"skeleton": {"legs_to_body": [1, 2, 3, 4]}})", "user.json");
  EXPECT_EQ(c.skeleton.legs_to_body, (std::array<int, 4>{1, 2, 3, 4}));
}

TEST(RunConfig, LrGroupsMapPrefixesToRatesAndNameTheirFaults) {
  const auto c = pc::apply_json(
      pc::RunConfig{}, R"({"train": {"pretrain": {"lr_groups": {"articulation": 1e-3, "encoder.stem": 2e-4}}}})",
      "user.json");
  ASSERT_EQ(c.train.pretrain.lr_groups.size(), 2u);
  EXPECT_DOUBLE_EQ(c.train.pretrain.lr_groups.at("articulation"), 1e-3);
  EXPECT_DOUBLE_EQ(c.train.pretrain.lr_groups.at("encoder.stem"), 2e-4);
  EXPECT_TRUE(c.train.stage1.lr_groups.empty());
  const auto text = pc::to_json(c);
  EXPECT_EQ(pc::to_json(pc::apply_json(pc::RunConfig{}, text, "round trip")), text);
  const auto not_object = error_of(R"({"train": {"pretrain": {"lr_groups": [1e-3]}}})");
  EXPECT_NE(not_object.find("'train.pretrain.lr_groups' must be a JSON object"), std::string::npos) << not_object;
  const auto not_number = error_of(R"({"train": {"stage1": {"lr_groups": {"articulation": "fast"}}}})");
  EXPECT_NE(not_number.find("'train.stage1.lr_groups.articulation' must be a number"), std::string::npos)
      << not_number;
  const auto negative = error_of(R"({"train": {"pretrain": {"lr_groups": {"articulation": -1e-3}}}})");
  EXPECT_NE(negative.find("lr_groups"), std::string::npos) << negative;
  EXPECT_NE(negative.find("articulation"), std::string::npos) << negative;
  EXPECT_NE(error_of(R"({"train": {"pretrain": {"lr_groups": {"": 1e-3}}}})"), "");
}

TEST(JsonInteger, AcceptsOnlyIntegersInTheRangeOfTheType) {
  using J = nlohmann::json;
  EXPECT_EQ(pony::json_integer<int>(J(7)), 7);
  EXPECT_EQ(pony::json_integer<int>(J(-7)), -7);
  EXPECT_EQ(pony::json_integer<int>(J(int64_t(INT32_MAX))), INT32_MAX);
  EXPECT_EQ(pony::json_integer<int>(J(int64_t(INT32_MIN))), INT32_MIN);
  EXPECT_EQ(pony::json_integer<int>(J(int64_t(INT32_MAX) + 1)), std::nullopt);
  EXPECT_EQ(pony::json_integer<int>(J(int64_t(INT32_MIN) - 1)), std::nullopt);
  EXPECT_EQ(pony::json_integer<int64_t>(J(UINT64_MAX)), std::nullopt);
  EXPECT_EQ(pony::json_integer<uint64_t>(J(UINT64_MAX)), UINT64_MAX);
  EXPECT_EQ(pony::json_integer<uint32_t>(J(-1)), std::nullopt);
  EXPECT_EQ(pony::json_integer<uint8_t>(J(256)), std::nullopt);
  for (const J& bad : {J(3.0), J(1e300), J(-1e300), J(std::nan("")), J("3"), J(true), J(nullptr), J::array({3})})
    EXPECT_EQ(pony::json_integer<int>(bad), std::nullopt) << bad.dump();
  try {
    pony::require_json_integer<int16_t>(J(40000), "f.json: field 'n'");
    ADD_FAILURE() << "no error";
  } catch (const pony::Error& e) {
    EXPECT_STREQ(e.what(), "f.json: field 'n' must be an integer in [-32768, 32767], got 40000");
  }
}

TEST(RunConfig, JsonRoundTripsEveryField) {
  auto c = pc::preset_config("cpu");
  c.train.seed = 12345;
  c.pose.translation_limit = {0.1, 0.3, 0.7};
  c.encoder.dino_weights = "w.safetensors";
  const std::string text = pc::to_json(c);
  const auto back = pc::apply_json(pc::RunConfig{}, text, "round trip");
  EXPECT_EQ(pc::to_json(back), text);
  EXPECT_EQ(back.train.seed, 12345u);
  EXPECT_DOUBLE_EQ(back.pose.translation_limit[2], 0.7);
  // Written configs differ from the defaults where the preset says so.
  EXPECT_NE(text, pc::to_json(pc::RunConfig{}));
}
