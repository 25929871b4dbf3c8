// test_scan.cpp: finding sequences and frames, and the validation of every frame: one error that
// names each bad file, the cap on its length, and skip_bad splitting sequences at bad frames.
#include <gtest/gtest.h>

#include <fstream>

#include <opencv2/imgcodecs.hpp>

#include "autodiff/error.h"
#include "core/data/dataset_scan.h"
#include "dataset_builder.h"

namespace pony::data {
namespace {

using testing::FrameSpec;
using testing::TempDir;
namespace fs = std::filesystem;

ScanOptions quiet(std::vector<std::string>* warnings = nullptr) {
  ScanOptions o;
  o.on_warning = [warnings](const std::string& w) {
    if (warnings) warnings->push_back(w);
  };
  return o;
}

void write_bytes(const fs::path& path, const std::string& bytes) {
  std::ofstream out(path, std::ios::binary);
  out << bytes;
}

std::string scan_error(const fs::path& root, const ScanOptions& options) {
  try {
    scan_dataset(root, "train", options);
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

TEST(Scan, SortsSequencesAndFramesAndSkipsShortSequences) {
  TempDir tmp;
  FrameSpec spec;
  testing::write_sequence(tmp.path() / "train" / "b_seq", 3, spec);
  testing::write_sequence(tmp.path() / "train" / "a_seq", 2, spec);
  testing::write_sequence(tmp.path() / "train" / "c_single", 1, spec);
  // Ids sort as names: write them out of order.
  testing::write_frame(tmp.path() / "train" / "a_seq", "000010", spec);
  std::vector<std::string> warnings;
  const DatasetIndex index = scan_dataset(tmp.path(), "train", quiet(&warnings));
  ASSERT_EQ(index.sequences.size(), 2u);
  EXPECT_EQ(index.sequences[0].name, "a_seq");
  EXPECT_EQ(index.sequences[1].name, "b_seq");
  ASSERT_EQ(index.sequences[0].frames.size(), 3u);
  EXPECT_EQ(index.sequences[0].frames[2].id, "000010");
  EXPECT_EQ(index.num_frames(), 6u);
  ASSERT_EQ(warnings.size(), 1u);
  EXPECT_NE(warnings[0].find("c_single"), std::string::npos);
  EXPECT_EQ(index.warnings, warnings);
  EXPECT_TRUE(index.sequences[0].frames[0].box.empty());
  EXPECT_FALSE(index.sequences[0].frames[0].feat.empty());
  EXPECT_TRUE(index.all_have_features);
}

TEST(Scan, ReadsDatasetJsonAndChecksTheImageSize) {
  TempDir tmp;
  FrameSpec spec;
  testing::write_sequence(tmp.path() / "train" / "a", 2, spec);
  write_text_atomic(tmp.path() / "dataset.json",
                    R"({"species": "horse", "image_size": 8, "fps": 12.5, "licence": "CC-BY-SA"})");
  const DatasetIndex index = scan_dataset(tmp.path(), "train", quiet());
  EXPECT_TRUE(index.has_info);
  EXPECT_EQ(index.species, "horse");
  EXPECT_EQ(index.image_size, 8);
  EXPECT_DOUBLE_EQ(index.fps, 12.5);

  write_text_atomic(tmp.path() / "dataset.json", R"({"image_size": 16})");
  const std::string e = scan_error(tmp.path(), quiet());
  EXPECT_NE(e.find("000000_rgb.png"), std::string::npos) << e;
  EXPECT_NE(e.find("image_size 16"), std::string::npos) << e;

  for (const char* bad : {R"({"image_size": "big"})", R"({"image_size": 1e300})", R"({"image_size": 8.0})"}) {
    write_text_atomic(tmp.path() / "dataset.json", bad);
    const std::string e2 = scan_error(tmp.path(), quiet());
    EXPECT_NE(e2.find("dataset.json"), std::string::npos) << bad << ": " << e2;
    EXPECT_NE(e2.find("image_size"), std::string::npos) << bad << ": " << e2;
  }
}

// Integers in ground-truth and dataset files are read checked: a float, an overflowing float
// (undefined behaviour in a plain cast; libFuzzer's finding) or an out-of-range integer is an
// error naming the file and the field, never a truncated or wrapped value.
TEST(Scan, GroundTruthIntegersAreCheckedAndNamed) {
  TempDir tmp;
  GroundTruth gt = testing::test_ground_truth(8, 3);
  gt.bones.push_back({"root", -1, {1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1}});
  const fs::path path = tmp.path() / "000000_gt.json";
  write_text_atomic(path, ground_truth_to_json(gt));
  const GroundTruth back = read_ground_truth(path);
  EXPECT_EQ(back.image_size, 8);
  EXPECT_EQ(back.frame, 3);
  ASSERT_EQ(back.bones.size(), 1u);
  EXPECT_EQ(back.bones[0].parent, -1);
  struct Case {
    std::string from, to, field;
  };
  const std::vector<Case> cases = {
      {"\"image_size\": 8", "\"image_size\": 1e300", "camera.image_size"},
      {"\"image_size\": 8", "\"image_size\": 8.5", "camera.image_size"},
      {"\"image_size\": 8", "\"image_size\": 4294967304", "camera.image_size"},
      {"\"frame\": 3", "\"frame\": -1e300", "frame"},
      {"\"parent\": -1", "\"parent\": 1e19", "bones[0].parent"},
  };
  const std::string good = ground_truth_to_json(gt);
  for (const auto& c : cases) {
    std::string text = good;
    const size_t at = text.find(c.from);
    ASSERT_NE(at, std::string::npos) << c.from << " not in\n" << text;
    text.replace(at, c.from.size(), c.to);
    write_text_atomic(path, text);
    try {
      (void)read_ground_truth(path);
      ADD_FAILURE() << c.to << " was accepted";
    } catch (const Error& e) {
      const std::string m = e.what();
      EXPECT_NE(m.find(path.string()), std::string::npos) << m;
      EXPECT_NE(m.find("field '" + c.field + "' must be an integer"), std::string::npos) << m;
    }
  }
}

// One bad frame of each kind in one sequence, between good ones:
//   0 1 good | 2 missing mask | 3 4 good | 5 corrupt mask | 6 mask size | 7 good | 8 empty mask |
//   9 non-square | 10 bad box | 11 feat width | 12 corrupt rgb | 13 bad gt | 14 15 good |
//   16 mask without RGB
struct BadDataset : ::testing::Test {
  TempDir tmp;
  fs::path seq;
  std::vector<fs::path> bad_files;
  void SetUp() override {
    seq = tmp.path() / "train" / "seq";
    FrameSpec spec;
    spec.gt = true;
    testing::write_sequence(seq, 16, spec);
    testing::write_sequence(tmp.path() / "train" / "clean", 2, spec);
    auto file = [&](int i, const std::string& suffix) { return seq / (testing::frame_id(i) + suffix); };
    fs::remove(file(2, "_mask.png"));
    bad_files.push_back(file(2, "_mask.png"));
    write_bytes(file(5, "_mask.png"), "this is not a png at all");
    bad_files.push_back(file(5, "_mask.png"));
    write_image_atomic(file(6, "_mask.png"), testing::test_mask(10, 1));
    bad_files.push_back(file(6, "_mask.png"));
    write_image_atomic(file(8, "_mask.png"), cv::Mat(8, 8, CV_8UC1, cv::Scalar(229)));
    bad_files.push_back(file(8, "_mask.png"));
    write_image_atomic(file(9, "_rgb.png"), cv::Mat(8, 9, CV_8UC3, cv::Scalar(1, 2, 3)));
    bad_files.push_back(file(9, "_rgb.png"));
    write_text_atomic(file(10, "_box.txt"), "10 1 2 three 4 5 6 7\n");
    bad_files.push_back(file(10, "_box.txt"));
    write_image_atomic(file(11, "_feat16.png"), cv::Mat(8, 50, CV_8UC3, cv::Scalar(127, 127, 127)));
    bad_files.push_back(file(11, "_feat16.png"));
    write_bytes(file(12, "_rgb.png"), std::string("\x89PNG\r\n\x1a\n", 8) + "garbage");
    bad_files.push_back(file(12, "_rgb.png"));
    write_text_atomic(file(13, "_gt.json"), "{\"asset\": 3");
    bad_files.push_back(file(13, "_gt.json"));
    write_image_atomic(file(16, "_mask.png"), testing::test_mask(8, 1));  // a mask without its RGB
    bad_files.push_back(file(16, "_rgb.png"));
  }
};

TEST_F(BadDataset, OneErrorNamesEveryBadFile) {
  const std::string e = scan_error(tmp.path(), quiet());
  ASSERT_FALSE(e.empty());
  EXPECT_NE(e.find("10 problem(s)"), std::string::npos) << e;
  EXPECT_NE(e.find("RGB crop is missing"), std::string::npos) << e;
  for (const auto& f : bad_files) EXPECT_NE(e.find(f.string() + ":"), std::string::npos) << f << "\n" << e;
  EXPECT_NE(e.find("mask is missing"), std::string::npos) << e;
  EXPECT_NE(e.find("empty"), std::string::npos) << e;
  EXPECT_NE(e.find("square"), std::string::npos) << e;
  EXPECT_NE(e.find("crop_w"), std::string::npos) << e;  // the field of the box that is not a number
  EXPECT_NE(e.find("10x10"), std::string::npos) << e;   // the mask size
  EXPECT_NE(e.find("50x8"), std::string::npos) << e;    // the feat16 size
  // Nothing about good frames.
  EXPECT_EQ(e.find("000007"), std::string::npos) << e;
  EXPECT_EQ(e.find("clean"), std::string::npos) << e;
}

TEST_F(BadDataset, SkipBadDropsBadFramesAndSplitsSequences) {
  ScanOptions options = quiet();
  options.skip_bad = true;
  const DatasetIndex index = scan_dataset(tmp.path(), "train", options);
  ASSERT_EQ(index.problems.size(), bad_files.size());
  for (size_t i = 0; i < bad_files.size(); ++i) EXPECT_EQ(index.problems[i].file, bad_files[i]) << i;
  // "clean", then "seq" in runs [0,1], [3,4], [14,15] (the run [7] is too short).
  ASSERT_EQ(index.sequences.size(), 4u);
  EXPECT_EQ(index.sequences[0].name, "clean");
  const std::vector<std::vector<std::string>> expected = {
      {"000000", "000001"}, {"000003", "000004"}, {"000014", "000015"}};
  for (int k = 0; k < 3; ++k) {
    const Sequence& s = index.sequences[size_t(k) + 1];
    EXPECT_EQ(s.name, "seq");
    EXPECT_EQ(s.part, k);
    std::vector<std::string> ids;
    for (const auto& f : s.frames) ids.push_back(f.id);
    EXPECT_EQ(ids, expected[size_t(k)]);
  }
  ASSERT_EQ(index.warnings.size(), 1u);
  const std::string report = format_problems(index.problems);
  EXPECT_NE(report.find(bad_files.back().string()), std::string::npos);
}

TEST(Scan, LongProblemListsAreCapped) {
  TempDir tmp;
  FrameSpec spec;
  spec.feat_size = 0;  // 25 frames without features: 25 problems
  testing::write_sequence(tmp.path() / "train" / "a", 25, spec);
  const std::string e = scan_error(tmp.path(), quiet());
  EXPECT_NE(e.find("25 problem(s)"), std::string::npos) << e;
  EXPECT_NE(e.find("and 5 more"), std::string::npos) << e;
  EXPECT_NE(e.find("000019_feat16.png"), std::string::npos) << e;
  EXPECT_EQ(e.find("000020_feat16.png"), std::string::npos) << e;
  EXPECT_LT(std::count(e.begin(), e.end(), '\n'), 25);

  ScanOptions optional = quiet();
  optional.features_optional = true;
  const DatasetIndex index = scan_dataset(tmp.path(), "train", optional);
  EXPECT_EQ(index.num_frames(), 25u);
  EXPECT_FALSE(index.all_have_features);
}

TEST(Scan, MissingSplitAndEmptySplitAreErrors) {
  TempDir tmp;
  EXPECT_THROW(scan_dataset(tmp.path(), "train", quiet()), Error);
  fs::create_directories(tmp.path() / "test" / "one");
  testing::write_frame(tmp.path() / "test" / "one", "000000", {});
  try {
    scan_dataset(tmp.path(), "test", quiet());
    FAIL() << "expected an error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("no sequence"), std::string::npos) << e.what();
  }
}

TEST(Scan, ImageHeaderReadsPngAndJpegWithoutDecoding) {
  TempDir tmp;
  write_image_atomic(tmp.path() / "a.png", cv::Mat(7, 13, CV_8UC3, cv::Scalar(0)));
  write_image_atomic(tmp.path() / "b.jpg", cv::Mat(9, 21, CV_8UC3, cv::Scalar(0)));
  write_image_atomic(tmp.path() / "c.png", cv::Mat(5, 6, CV_8UC1, cv::Scalar(0)));
  const ImageHeader a = read_image_header(tmp.path() / "a.png");
  EXPECT_EQ(a.width, 13);
  EXPECT_EQ(a.height, 7);
  EXPECT_EQ(a.channels, 3);
  EXPECT_EQ(a.depth, 8);
  const ImageHeader b = read_image_header(tmp.path() / "b.jpg");
  EXPECT_EQ(b.width, 21);
  EXPECT_EQ(b.height, 9);
  EXPECT_EQ(b.channels, 3);
  EXPECT_EQ(read_image_header(tmp.path() / "c.png").channels, 1);
  write_bytes(tmp.path() / "d.jpg", std::string("\xFF\xD8\xFF\xE0\x00\x10JFIF", 10));
  EXPECT_THROW(read_image_header(tmp.path() / "d.jpg"), Error);
  EXPECT_THROW(read_image_header(tmp.path() / "missing.png"), Error);
}

}  // namespace
}  // namespace pony::data
