// test_synth_dataset.cpp: a tiny procedural dataset (2 train + 1 test sequences x 4 frames, 64 px)
// written by run_synth, checked file by file: the layout and dataset.json, keypoints against the
// camera of _gt.json, the mask and feat16 against an independent Embree ray cast of the mesh
// rebuilt from the rig and the _gt.json bones, determinism and seed sensitivity.
#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <cmath>
#include <functional>
#include <map>
#include <set>
#include <nlohmann/json.hpp>
#include <opencv2/imgproc.hpp>

#include "autodiff/error.h"
#include "core/data/dataset_format.h"
#include "core/synth/contact_sheet.h"
#include "core/synth/procedural_animal.h"
#include "core/synth/raycast.h"
#include "core/synth/synth.h"
#include "core/zeroad/zeroad_animal.h"
#include "synth_test_util.h"

namespace {

namespace fs = std::filesystem;
using namespace pony::data;
using synth_test::ScratchDir;

std::map<std::string, std::string> tiny_options(const fs::path& out, const std::string& seed) {
  return {{"source", "procedural"}, {"assets", "2"},   {"test-assets", "1"}, {"sequences", "2"},
          {"test-sequences", "1"},  {"frames", "4"},   {"size", "64"},       {"fps", "10"},
          {"seed", seed},           {"camera", "mixed"}, {"background", "mixed"}, {"out", out.string()},
          {"quiet", "1"}};
}

std::vector<fs::path> all_files(const fs::path& root) {
  std::vector<fs::path> out;
  for (const auto& e : fs::recursive_directory_iterator(root))
    if (e.is_regular_file()) out.push_back(fs::relative(e.path(), root));
  std::sort(out.begin(), out.end());
  return out;
}

std::vector<fs::path> frame_prefixes(const fs::path& root) {
  std::vector<fs::path> out;
  for (const char* split : {"train", "test"})
    for (const auto& seq : fs::directory_iterator(root / split))
      for (const auto& e : fs::directory_iterator(seq.path())) {
        const std::string n = e.path().filename().string();
        if (n.size() > 8 && n.substr(n.size() - 8) == "_rgb.png") out.push_back(seq.path() / n.substr(0, n.size() - 8));
      }
  std::sort(out.begin(), out.end());
  return out;
}

class SynthDataset : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new ScratchDir("dataset");
    summary_ = run_synth(synth_options_from_strings(tiny_options(dir_->path() / "a", "7")));
  }
  static void TearDownTestSuite() {
    delete dir_;
    dir_ = nullptr;
  }
  static fs::path root() { return dir_->path() / "a"; }

  // The rig of a ground truth's asset: procedural seeds 1, 2 (train) and 100001 (test).
  static const AnimalRig& rig_of(const std::string& name) {
    static std::map<std::string, AnimalRig> rigs;
    if (rigs.empty())
      for (uint64_t seed : {1ull, 2ull, 100001ull}) {
        AnimalRig r = make_procedural_animal(seed);
        rigs[r.name] = std::move(r);
      }
    auto it = rigs.find(name);
    if (it == rigs.end()) throw std::runtime_error("no procedural rig named " + name);
    return it->second;
  }

  static ScratchDir* dir_;
  static SynthSummary summary_;
};
ScratchDir* SynthDataset::dir_ = nullptr;
SynthSummary SynthDataset::summary_;

// World vertices rebuilt from the rest mesh and the ground-truth bone worlds:
// v = sum_b w_b * world_b * R_b^-1 * v_rest (world_b = root * A_b).
std::vector<float> world_vertices_from_gt(const AnimalRig& rig, const GroundTruth& gt) {
  std::vector<Eigen::Matrix4d> m(size_t(rig.num_bones()));
  for (int b = 0; b < rig.num_bones(); ++b) {
    Eigen::Matrix4d w, r;
    const Mat4 rest = to_matrix(rig.bone_rest[size_t(b)]);
    for (int i = 0; i < 16; ++i) {
      w(i / 4, i % 4) = gt.bones[size_t(b)].world[size_t(i)];
      r(i / 4, i % 4) = rest[size_t(i)];
    }
    m[size_t(b)] = w * r.inverse();
  }
  std::vector<float> out(rig.positions.size());
  for (int64_t v = 0; v < rig.num_vertices(); ++v) {
    const Eigen::Vector4d p(rig.positions[size_t(3 * v)], rig.positions[size_t(3 * v + 1)],
                            rig.positions[size_t(3 * v + 2)], 1);
    Eigen::Vector4d q = Eigen::Vector4d::Zero();
    for (int k = 0; k < 4; ++k) {
      const int j = rig.joints[size_t(v)][size_t(k)];
      if (j >= 0) q += double(rig.weights[size_t(v)][size_t(k)]) * (m[size_t(j)] * p);
    }
    for (int d = 0; d < 3; ++d) out[size_t(3 * v + d)] = float(q[d]);
  }
  return out;
}

struct GtCamera {
  Eigen::Matrix3d R;
  Eigen::Vector3d t, centre;
  double f_px;
  int S;
  explicit GtCamera(const GroundTruth& gt) {
    Eigen::Matrix4d w2c;
    for (int i = 0; i < 16; ++i) w2c(i / 4, i % 4) = gt.w2c[size_t(i)];
    R = w2c.topLeftCorner<3, 3>();
    t = w2c.topRightCorner<3, 1>();
    centre = -R.transpose() * t;
    S = gt.image_size;
    f_px = 0.5 * S / std::tan(gt.fov_y_deg * M_PI / 360.0);
  }
  // World direction of the ray through crop pixel position (u, v).
  std::array<float, 3> ray(double u, double v) const {
    const Eigen::Vector3d d = R.transpose() * Eigen::Vector3d((u - 0.5 * S) / f_px, -(v - 0.5 * S) / f_px, -1.0);
    return {float(d.x()), float(d.y()), float(d.z())};
  }
  std::array<float, 3> origin() const { return {float(centre.x()), float(centre.y()), float(centre.z())}; }
};

TEST_F(SynthDataset, WritesTheLayoutAndDatasetJson) {
  EXPECT_EQ(summary_.frames, 12);
  const auto prefixes = frame_prefixes(root());
  ASSERT_EQ(prefixes.size(), 12u);
  for (const auto& p : prefixes) {
    for (const char* suffix : {"_rgb.png", "_mask.png", "_box.txt", "_feat16.png", "_gt.json"})
      EXPECT_TRUE(fs::is_regular_file(p.string() + suffix)) << p << suffix;
    const cv::Mat rgb = read_image_rgb(p.string() + "_rgb.png");
    const cv::Mat mask = read_image_grey(p.string() + "_mask.png");
    const cv::Mat feat = read_image_rgb(p.string() + "_feat16.png");
    EXPECT_EQ(rgb.rows, 64);
    EXPECT_EQ(rgb.cols, 64);
    EXPECT_EQ(mask.rows, 64);
    EXPECT_EQ(feat.cols, 6 * 64);
    const BoxRecord box = read_box(p.string() + "_box.txt");
    EXPECT_EQ(box.full_w, 1280);
    EXPECT_EQ(box.full_h, 720);
    EXPECT_GT(box.crop_w, 0);
    EXPECT_EQ(box.crop_w, box.crop_h);
    const GroundTruth gt = read_ground_truth(p.string() + "_gt.json");
    EXPECT_EQ(gt.image_size, 64);
    EXPECT_EQ(gt.keypoints_2d.size(), size_t(kNumKeypoints));
    EXPECT_EQ(gt.keypoints_3d.size(), size_t(kNumKeypoints));
    EXPECT_EQ(int(gt.bones.size()), rig_of(gt.asset).num_bones());
    EXPECT_EQ(box.frame_id, gt.frame);
    // The animal is in view: a good part of the crop is foreground.
    int fg = 0;
    for (int i = 0; i < mask.rows * mask.cols; ++i) fg += mask.data[i] > kMaskForegroundByte;
    EXPECT_GT(fg, 64 * 64 / 20) << p;
  }
  // No temporary files are left behind.
  for (const auto& f : all_files(root())) EXPECT_EQ(f.string().find(".tmp"), std::string::npos) << f;
  const auto j = nlohmann::json::parse(synth_test::read_bytes(root() / "dataset.json"));
  EXPECT_EQ(j["source"], "procedural");
  EXPECT_EQ(j["image_size"], 64);
  EXPECT_EQ(j["feature"], "oracle-v1");
  EXPECT_EQ(j["keypoint_names"].size(), size_t(kNumKeypoints));
  EXPECT_EQ(j["seed"], 7);
  EXPECT_EQ(j["train"]["sequences"].size(), 2u);
  EXPECT_EQ(j["test"]["sequences"].size(), 1u);
  // Procedural animals move at their gait's ground speed and have one coat each.
  for (const char* split : {"train", "test"})
    for (const auto& q : j[split]["sequences"]) {
      EXPECT_EQ(q["speed_from"], "gait") << q["name"];
      EXPECT_GE(q["speed_body_lengths_per_s"].get<double>(), 0.0) << q["name"];
      EXPECT_FALSE(q.contains("texture_variant")) << q["name"];
    }
  // The held-out animal is not among the training ones.
  for (const auto& a : j["test"]["assets"])
    for (const auto& b : j["train"]["assets"]) EXPECT_NE(a, b);
}

TEST_F(SynthDataset, KeypointsProjectWithTheGroundTruthCamera) {
  int visible = 0, total = 0;
  for (const auto& p : frame_prefixes(root())) {
    const GroundTruth gt = read_ground_truth(p.string() + "_gt.json");
    Eigen::Matrix4d w2c;
    for (int i = 0; i < 16; ++i) w2c(i / 4, i % 4) = gt.w2c[size_t(i)];
    for (int k = 0; k < kNumKeypoints; ++k) {
      const auto& w = gt.keypoints_3d[size_t(k)];
      const Eigen::Vector4d c = w2c * Eigen::Vector4d(w[0], w[1], w[2], 1);
      ASSERT_LT(c.z(), 0) << "keypoint behind the camera";
      const double f = 1 / std::tan(gt.fov_y_deg * M_PI / 360);
      const double u = (f * c.x() / -c.z() + 1) * gt.image_size / 2, v = (1 - f * c.y() / -c.z()) * gt.image_size / 2;
      EXPECT_NEAR(u, gt.keypoints_2d[size_t(k)][0], 0.5);
      EXPECT_NEAR(v, gt.keypoints_2d[size_t(k)][1], 0.5);
      visible += gt.keypoints_2d[size_t(k)][2] > 0.5;
      ++total;
    }
  }
  // Side-ish views see most keypoints but never all (the far legs hide behind the body).
  EXPECT_GT(visible, total / 3);
  EXPECT_LT(visible, total);
}

// Per-pixel ray casts; `interior` pixels have a 3x3 neighbourhood that agrees: all miss, or all
// hit one continuous piece of surface (canonical rest points of the neighbours within `reach` of
// the centre's, so no occluding contour crosses the pixel).
struct CastImage {
  int S = 0;
  std::vector<MeshRaycaster::Hit> hits;
  std::vector<std::array<float, 3>> canonical;  // rest canonical point of each hit
  bool interior(int x, int y, float reach) const {
    const size_t c = size_t(y * S + x);
    for (int dy = -1; dy <= 1; ++dy)
      for (int dx = -1; dx <= 1; ++dx) {
        const int xx = x + dx, yy = y + dy;
        if (xx < 0 || yy < 0 || xx >= S || yy >= S) return false;
        const size_t n = size_t(yy * S + xx);
        if (hits[n].hit != hits[c].hit) return false;
        if (hits[c].hit && reach > 0) {
          float d2 = 0;
          for (int k = 0; k < 3; ++k) d2 += (canonical[n][size_t(k)] - canonical[c][size_t(k)]) * (canonical[n][size_t(k)] - canonical[c][size_t(k)]);
          if (d2 > reach * reach) return false;
        }
      }
    return true;
  }
};

// Canonical rest position of a hit: Embree's barycentrics on the posed face applied to the rest face.
std::array<float, 3> canonical_point(const AnimalRig& rig, const MeshRaycaster::Hit& h) {
  const int32_t* fv = &rig.faces[size_t(3 * h.face)];
  const float b[3] = {1 - h.u - h.v, h.u, h.v};
  std::array<float, 3> q{0, 0, 0};
  for (int k = 0; k < 3; ++k) {
    const auto c = rig.to_canonical({rig.positions[size_t(3 * fv[k])], rig.positions[size_t(3 * fv[k] + 1)],
                                     rig.positions[size_t(3 * fv[k] + 2)]});
    for (int d = 0; d < 3; ++d) q[size_t(d)] += b[k] * c[size_t(d)];
  }
  return q;
}

CastImage cast(const AnimalRig& rig, const GroundTruth& gt) {
  const std::vector<float> world = world_vertices_from_gt(rig, gt);
  const MeshRaycaster mesh(world.data(), rig.num_vertices(), rig.faces.data(), rig.num_faces());
  const GtCamera cam(gt);
  CastImage img;
  img.S = gt.image_size;
  img.hits.resize(size_t(img.S * img.S));
  img.canonical.resize(img.hits.size());
  for (int y = 0; y < img.S; ++y)
    for (int x = 0; x < img.S; ++x) {
      const size_t i = size_t(y * img.S + x);
      img.hits[i] = mesh.intersect(cam.origin(), cam.ray(x + 0.5, y + 0.5), 0.0f, std::numeric_limits<float>::infinity());
      if (img.hits[i].hit) img.canonical[i] = canonical_point(rig, img.hits[i]);
    }
  return img;
}

TEST_F(SynthDataset, MaskAgreesWithAnIndependentRayCast) {
  int64_t agree = 0, counted = 0, hits = 0;
  for (const auto& p : frame_prefixes(root())) {
    const GroundTruth gt = read_ground_truth(p.string() + "_gt.json");
    const cv::Mat mask = read_image_grey(p.string() + "_mask.png");
    const CastImage img = cast(rig_of(gt.asset), gt);
    for (int y = 0; y < img.S; ++y)
      for (int x = 0; x < img.S; ++x) {
        if (!img.interior(x, y, 0.0f)) continue;
        const bool hit = img.hits[size_t(y * img.S + x)].hit;
        agree += hit == (mask.at<uint8_t>(y, x) > kMaskForegroundByte);
        hits += hit;
        ++counted;
      }
  }
  ASSERT_GT(counted, 12 * 64 * 64 / 2);
  ASSERT_GT(hits, counted / 20);
  EXPECT_GE(double(agree), 0.99 * double(counted)) << agree << " of " << counted;
}

TEST_F(SynthDataset, Feat16IsTheOracleOfTheRestPoint) {
  int64_t checked = 0, background = 0;
  for (const auto& p : frame_prefixes(root())) {
    const GroundTruth gt = read_ground_truth(p.string() + "_gt.json");
    const AnimalRig& rig = rig_of(gt.asset);
    const std::vector<float> targets = decode_feat16_targets(read_image_rgb(p.string() + "_feat16.png"));
    const CastImage img = cast(rig, gt);
    for (int y = 0; y < img.S; ++y)
      for (int x = 0; x < img.S; ++x) {
        if (!img.interior(x, y, 0.15f)) continue;
        const float* got = &targets[size_t(y * img.S + x) * kFeatureChannels];
        const auto& h = img.hits[size_t(y * img.S + x)];
        float want[kFeatureChannels];
        if (h.hit) {
          oracle_feature(img.canonical[size_t(y * img.S + x)].data(), want);
          ++checked;
        } else {
          for (float& w : want) w = 0;
          ++background;
        }
        for (int c = 0; c < kFeatureChannels; ++c)
          ASSERT_NEAR(got[c], (want[c] + 1) * 127.0f / 255.0f, 1.0f / 255 + 2e-3f)
              << p << " pixel " << x << "," << y << " channel " << c;
      }
  }
  EXPECT_GT(checked, 500);
  EXPECT_GT(background, 500);
}

TEST_F(SynthDataset, SameSeedSameBytesOtherSeedOtherBytes) {
  ScratchDir other("determinism");
  run_synth(synth_options_from_strings(tiny_options(other.path() / "b", "7")));
  const auto files_a = all_files(root()), files_b = all_files(other.path() / "b");
  ASSERT_EQ(files_a, files_b);
  for (const auto& f : files_a)
    ASSERT_EQ(synth_test::read_bytes(root() / f), synth_test::read_bytes(other.path() / "b" / f)) << f;

  run_synth(synth_options_from_strings(tiny_options(other.path() / "c", "8")));
  int differing = 0, compared = 0;
  for (const auto& p : frame_prefixes(other.path() / "c")) {
    const fs::path rel = fs::relative(p, other.path() / "c");
    const std::string a = synth_test::read_bytes(root() / (rel.string() + "_rgb.png"));
    differing += a != synth_test::read_bytes(p.string() + "_rgb.png");
    ++compared;
  }
  EXPECT_EQ(compared, 12);
  EXPECT_EQ(differing, compared);
}

TEST_F(SynthDataset, ContactSheetShowsTheFilesOnDisk) {
  ContactSheetOptions o;
  o.frames = 2;
  o.tile = 32;
  const cv::Mat sheet = make_contact_sheet(root(), o);
  // 3 sequences (2 train, 1 test) x 2 frames of (rgb, mask, feature tile).
  ASSERT_EQ(sheet.rows, 3 * 32);
  ASSERT_EQ(sheet.cols, 6 * 32);
  // The first row's second tile is the first train sequence's first mask, scaled 64 -> 32 px.
  std::vector<fs::path> train;
  for (const auto& p : frame_prefixes(root()))
    if (p.parent_path().parent_path().filename() == "train") train.push_back(p);
  ASSERT_FALSE(train.empty());
  const cv::Mat mask = read_image_grey(train.front().string() + "_mask.png");
  cv::Mat small;
  cv::resize(mask, small, cv::Size(32, 32), 0, 0, cv::INTER_AREA);
  for (int y = 0; y < 32; ++y)
    for (int x = 0; x < 32; ++x) ASSERT_EQ(sheet.at<cv::Vec3b>(y, 32 + x)[1], small.at<uint8_t>(y, x)) << x << "," << y;
  ScratchDir empty("sheet_empty");
  EXPECT_THROW(make_contact_sheet(empty.path()), pony::Error);
}

TEST(SynthOptions, BadOptionsThrow) {
  ScratchDir tmp("options");
  auto with = [&](const std::string& k, const std::string& v) {
    auto o = tiny_options(tmp.path() / "x", "1");
    o[k] = v;
    return o;
  };
  EXPECT_THROW(synth_options_from_strings(with("no-such-option", "1")), pony::Error);
  EXPECT_THROW(synth_options_from_strings(with("frames", "1")), pony::Error);
  EXPECT_THROW(synth_options_from_strings(with("frames", "four")), pony::Error);
  EXPECT_THROW(synth_options_from_strings(with("size", "8")), pony::Error);
  EXPECT_THROW(synth_options_from_strings(with("camera", "drone")), pony::Error);
  EXPECT_THROW(synth_options_from_strings(with("distance", "3,1")), pony::Error);
  EXPECT_THROW(synth_options_from_strings(with("fov", "10,abc")), pony::Error);
  EXPECT_THROW(synth_options_from_strings(with("light", "0.2,1.5")), pony::Error);
  EXPECT_THROW(synth_options_from_strings(with("source", "blender")), pony::Error);
  EXPECT_THROW(synth_options_from_strings(with("background", (tmp.path() / "missing").string())), pony::Error);
  EXPECT_THROW(synth_options_from_strings(with("seed", "-3")), pony::Error);
  EXPECT_THROW(synth_options_from_strings(with("out", "")), pony::Error);
  EXPECT_THROW(run_synth(synth_options_from_strings(with("clips", "moonwalk"))), pony::Error);
  EXPECT_THROW(run_synth(synth_options_from_strings(with("assets", "3,x"))), pony::Error);
  // A test asset that is also a training asset.
  auto overlap = with("assets", "5,6");
  overlap["test-assets"] = "procedural_6";
  EXPECT_THROW(run_synth(synth_options_from_strings(overlap)), pony::Error);
  // A non-empty output directory needs --overwrite.
  fs::create_directories(tmp.path() / "full");
  { std::ofstream(tmp.path() / "full" / "keep.txt") << "x"; }
  EXPECT_THROW(run_synth(synth_options_from_strings(with("out", (tmp.path() / "full").string()))), pony::Error);
  EXPECT_TRUE(fs::exists(tmp.path() / "full" / "keep.txt"));
  EXPECT_FALSE(fs::exists(tmp.path() / "full" / "dataset.json"));
}

// Many 2-frame 16 px sequences, for tests that look at per-sequence draws in dataset.json.
std::map<std::string, std::string> many_small(const fs::path& out, int sequences) {
  auto o = tiny_options(out, "3");
  o["sequences"] = std::to_string(sequences);
  o["test-sequences"] = "0";
  o["frames"] = "2";
  o["size"] = "16";
  o["spp"] = "1";
  return o;
}

std::string error_of(const std::function<void()>& fn) {
  try {
    fn();
  } catch (const pony::Error& e) {
    return e.what();
  }
  return "";
}

TEST(SynthOptions, BackgroundsFolderJoinsTheMix) {
  ScratchDir tmp("backgrounds");
  fs::create_directories(tmp.path() / "empty");
  fs::create_directories(tmp.path() / "photos");
  for (int k = 0; k < 2; ++k) {
    cv::Mat img(40 + 10 * k, 60, CV_8UC3, cv::Scalar(30 + 100 * k, 200, 90));
    cv::circle(img, {20, 20}, 9, cv::Scalar(250, 10, 10), -1);
    write_image_atomic(tmp.path() / "photos" / ("p" + std::to_string(k) + ".png"), img);
  }
  auto with = [&](const std::string& dir, const std::string& background = "mixed") {
    auto o = many_small(tmp.path() / "out", 18);
    o["backgrounds"] = dir;
    o["background"] = background;
    return o;
  };
  const std::string empty = error_of([&] { synth_options_from_strings(with((tmp.path() / "empty").string())); });
  EXPECT_NE(empty.find("--backgrounds"), std::string::npos) << empty;
  EXPECT_NE(empty.find("no .png/.jpg images"), std::string::npos) << empty;
  const std::string missing = error_of([&] { synth_options_from_strings(with((tmp.path() / "nowhere").string())); });
  EXPECT_NE(missing.find("not a directory"), std::string::npos) << missing;
  const std::string solid = error_of([&] { synth_options_from_strings(with((tmp.path() / "photos").string(), "solid")); });
  EXPECT_NE(solid.find("--background mixed"), std::string::npos) << solid;

  run_synth(synth_options_from_strings(with((tmp.path() / "photos").string())));
  const auto j = nlohmann::json::parse(synth_test::read_bytes(tmp.path() / "out" / "dataset.json"));
  std::map<std::string, int> kinds;
  for (const auto& q : j["train"]["sequences"]) ++kinds[q["background"].get<std::string>()];
  EXPECT_EQ(kinds.size(), 3u);  // 18 draws of three equally likely kinds
  for (const auto& [k, n] : kinds) EXPECT_GE(n, 2) << k;
  EXPECT_EQ(j["options"]["backgrounds"], (tmp.path() / "photos").string());

  // A photo that does not decode fails the run before anything is written.
  fs::create_directories(tmp.path() / "bad");
  { std::ofstream(tmp.path() / "bad" / "broken.png") << "not a png"; }
  auto bad = with((tmp.path() / "bad").string());
  bad["out"] = (tmp.path() / "out_bad").string();
  const std::string broken = error_of([&] { run_synth(synth_options_from_strings(bad)); });
  EXPECT_NE(broken.find("broken.png"), std::string::npos) << broken;
  EXPECT_FALSE(fs::exists(tmp.path() / "out_bad" / "train"));
  EXPECT_FALSE(fs::exists(tmp.path() / "out_bad" / "dataset.json"));
}

// 0 A.D. coats: every sequence draws a texture variant of its asset, recorded in dataset.json,
// with its ground speed estimated from the paws.
TEST(SynthZeroAd, SequencesDrawTextureVariants) {
  const fs::path cache = zeroad_cache_dir();
  if (!zeroad_cache_ready(cache)) GTEST_SKIP() << "0 A.D. cache missing: run scripts/fetch-0ad";
  ScratchDir tmp("coats");
  auto o = many_small(tmp.path() / "out", 8);
  o["source"] = "0ad";
  o["assets"] = "horse";
  o.erase("test-assets");
  o["clips"] = "walk";
  o["background"] = "solid";
  o["size"] = "32";
  run_synth(synth_options_from_strings(o));
  const auto j = nlohmann::json::parse(synth_test::read_bytes(tmp.path() / "out" / "dataset.json"));
  std::vector<std::string> known;
  for (const auto& v : zeroad_texture_variants(cache, "horse")) known.push_back(v.first);
  ASSERT_GE(known.size(), 2u);
  std::set<std::string> drawn;
  for (const auto& q : j["train"]["sequences"]) {
    const std::string v = q.value("texture_variant", "");
    EXPECT_NE(std::find(known.begin(), known.end(), v), known.end()) << q["name"] << ": '" << v << "'";
    EXPECT_EQ(q["speed_from"], "paws") << q["name"];
    drawn.insert(v);
  }
  EXPECT_GE(drawn.size(), 3u);  // 8 draws among the horse's coats
}

}  // namespace
