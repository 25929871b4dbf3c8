// animate_test.cpp: `pony animate` (core/infer/animate.h) on a tiny-preset model with the motion
// VAE and random weights, saved and loaded through the checkpoint code, animating a synthetic
// 64x64 image (an ellipse on a textured background, its mask and feat16 map): every output
// exists and parses (glb with skin and animation through tinygltf, mp4 frame count through
// cv::VideoCapture, PNG frames, animate.json), fine-tuning lowers the rgb loss and changes only
// texture.* parameters, the estimated-mask path, and bad inputs (library errors and the CLI's
// exit status 2, both naming the file).
#include "core/infer/animate.h"

#include <gtest/gtest.h>
#include <tiny_gltf.h>
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>
#include <set>
#include <sstream>

#include "autodiff/error.h"
#include "core/config/run_config.h"
#include "core/data/dataset_format.h"
#include "core/infer/video_writer.h"
#include "core/train/checkpoints.h"
#include "core/train/predict_frames.h"

namespace fs = std::filesystem;
using namespace pony;

namespace {

constexpr int kImage = 64;

fs::path scratch() {
  static const fs::path d = [] {
    fs::path p = fs::temp_directory_path() / ("pony_animate_test_" + std::to_string(getpid()));
    fs::remove_all(p);
    fs::create_directories(p);
    return p;
  }();
  return d;
}

// A tiny model with the VAE and random weights as a run's checkpoint (iteration 40: every
// schedule gate of the tiny preset is open).
fs::path tiny_run() {
  static const fs::path run = [] {
    const fs::path r = scratch() / "run";
    config::RunConfig cfg = config::preset_config("tiny");
    cfg.train.seed = 5;
    train::PonymationModel model(cfg, false, true);
    train::Checkpoints ck(r / "checkpoints", 2);
    ck.save(model.params(), nullptr, 40, Rng(5), "stage2", 30, config::to_json(cfg));
    return r;
  }();
  return run;
}

// horse_rgb.png, horse_mask.png and horse_feat16.png (the dataset naming) in DIR/img.
struct Images {
  fs::path rgb, mask, feat;
};
Images synthetic_image() {
  static const Images im = [] {
    const fs::path d = scratch() / "img";
    fs::create_directories(d);
    cv::Mat rgb(kImage, kImage, CV_8UC3), mask(kImage, kImage, CV_8UC1, cv::Scalar(0));
    for (int y = 0; y < kImage; ++y)
      for (int x = 0; x < kImage; ++x) rgb.at<cv::Vec3b>(y, x) = cv::Vec3b(uint8_t(60 + x), uint8_t(90 + y), 140);
    cv::ellipse(mask, cv::Point(32, 34), cv::Size(22, 13), 0, 0, 360, cv::Scalar(255), cv::FILLED);
    std::vector<float> feat(size_t(kImage) * kImage * 16, 0.0f);
    for (int y = 0; y < kImage; ++y)
      for (int x = 0; x < kImage; ++x) {
        if (!mask.at<uint8_t>(y, x)) continue;
        // A smooth unit-length field along the body, as the oracle's features are.
        const float u = float(x) / kImage, v = float(y) / kImage;
        rgb.at<cv::Vec3b>(y, x) = cv::Vec3b(uint8_t(150 + 60 * u), uint8_t(90 + 40 * v), 40);
        float* f = feat.data() + (size_t(y) * kImage + x) * 16;
        double n = 0;
        for (int k = 0; k < 16; ++k) n += std::pow(f[k] = std::sin(3.1f * u * (k + 1) + 1.7f * v + 0.3f * k), 2);
        for (int k = 0; k < 16; ++k) f[k] = float(f[k] / std::sqrt(n));
      }
    Images out{d / "horse_rgb.png", d / "horse_mask.png", d / "horse_feat16.png"};
    data::write_image_atomic(out.rgb, rgb);
    data::write_image_atomic(out.mask, mask);
    data::write_image_atomic(out.feat, data::encode_feat16(feat.data(), kImage, kImage));
    return out;
  }();
  return im;
}

// The scratch directory goes when the tests are done (each ctest process has its own).
class RemoveScratch : public ::testing::Environment {
 public:
  void TearDown() override {
    std::error_code ec;
    fs::remove_all(scratch(), ec);
  }
};
[[maybe_unused]] ::testing::Environment* const kRemoveScratch = ::testing::AddGlobalTestEnvironment(new RemoveScratch);

nlohmann::json read_json(const fs::path& p) {
  std::ifstream in(p);
  EXPECT_TRUE(in.good()) << p;
  return nlohmann::json::parse(in);
}

std::string error_of(const std::function<void()>& f) {
  try {
    f();
  } catch (const Error& e) {
    return e.what();
  }
  return "(no pony::Error)";
}

// Runs the pony binary; returns the exit status, stderr in `err`.
int run_pony(const std::string& args, std::string& err) {
  const fs::path log = scratch() / "stderr.txt";
  const std::string cmd = std::string(PONY_BIN) + " " + args + " >/dev/null 2>" + log.string();
  const int status = std::system(cmd.c_str());
  std::ifstream in(log);
  std::stringstream s;
  s << in.rdbuf();
  err = s.str();
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

}  // namespace

TEST(Animate, WritesEveryOutputAndTheyParse) {
  train::LoadedModel m = train::load_model(tiny_run());
  ASSERT_TRUE(m.model->has_vae());
  const Images im = synthetic_image();
  infer::AnimateInputs in;
  in.image = im.rgb;
  in.mask = im.mask;
  infer::AnimateOptions o;
  o.out_dir = scratch() / "out_full";
  const int window = m.model->config().train.stage2.frames;
  o.frames = window + 2;  // past the VAE's window: chained samples
  o.turntable_frames = 5;
  o.video_size = 64;
  o.fps = 8;
  o.seed = 3;
  o.chain_steps = 5;
  std::vector<std::string> notes;
  const infer::AnimateReport r =
      infer::animate(*m.model, m.iter, in, o, [&](const std::string& s) { notes.push_back(s); });
  EXPECT_EQ(r.mask_source, "file");
  EXPECT_EQ(r.features_source, "sibling");  // horse_feat16.png beside horse_rgb.png
  EXPECT_EQ(r.frames, window + 2);

  // animation.glb: a 21-joint skin, one rotation channel per bone with T keys at t / fps, and the
  // root's translation and rotation.
  tinygltf::Model g;
  tinygltf::TinyGLTF loader;
  std::string err, warn;
  ASSERT_TRUE(loader.LoadBinaryFromFile(&g, &err, &warn, (o.out_dir / "animation.glb").string())) << err;
  ASSERT_EQ(g.skins.size(), 1u);
  EXPECT_EQ(g.skins[0].joints.size(), size_t(kNumBones + 1));
  const auto& prim = g.meshes.at(0).primitives.at(0);
  EXPECT_TRUE(prim.attributes.count("COLOR_0") && prim.attributes.count("JOINTS_0") &&
              prim.attributes.count("WEIGHTS_0"));
  ASSERT_EQ(g.animations.size(), 1u);
  std::map<std::string, int> paths;
  for (const auto& ch : g.animations[0].channels) {
    ++paths[ch.target_path];
    const auto& s = g.animations[0].samplers[size_t(ch.sampler)];
    EXPECT_EQ(g.accessors[size_t(s.input)].count, size_t(o.frames));
    EXPECT_NEAR(g.accessors[size_t(s.input)].maxValues.at(0), (o.frames - 1) / o.fps, 1e-6);
  }
  EXPECT_EQ(paths["rotation"], kNumBones + 1);
  EXPECT_EQ(paths["translation"], 1);

  // animation.mp4: the input-camera frames, then the turntable.
  cv::VideoCapture video((o.out_dir / "animation.mp4").string());
  ASSERT_TRUE(video.isOpened());
  int frames = 0;
  cv::Mat f;
  while (video.read(f)) {
    EXPECT_EQ(f.cols, 64);
    EXPECT_EQ(f.rows, 64);
    ++frames;
  }
  EXPECT_EQ(frames, o.frames + 5);

  // PNG frames of the input camera; the animal moves between them and is not just background.
  std::vector<cv::Mat> pngs;
  for (int t = 0; t < o.frames; ++t) {
    char name[32];
    std::snprintf(name, sizeof(name), "frame_%04d.png", t);
    pngs.push_back(cv::imread((o.out_dir / "frames" / name).string(), cv::IMREAD_COLOR));
    ASSERT_FALSE(pngs.back().empty()) << name;
    EXPECT_EQ(pngs.back().size(), cv::Size(64, 64));
  }
  cv::Mat grey;
  cv::cvtColor(pngs[0], grey, cv::COLOR_BGR2GRAY);
  cv::Mat off;
  cv::absdiff(grey, cv::Scalar(128), off);
  EXPECT_GT(cv::countNonZero(off > 3), 20) << "the first frame shows nothing but background";
  EXPECT_GT(cv::norm(pngs.front(), pngs.back(), cv::NORM_L1), 0) << "the sampled motion does not move the mesh";

  // animate.json lists the files, the stages' timings, the seed and the mask source.
  const nlohmann::json j = read_json(o.out_dir / "animate.json");
  EXPECT_EQ(j.at("mask_source"), "file");
  EXPECT_EQ(j.at("seed").get<int>(), 3);
  EXPECT_EQ(j.at("frames").get<int>(), o.frames);
  for (const char* key : {"seconds", "cpu_seconds"}) {
    const double total = j.at(key).at("total").get<double>();
    double sum = 0;
    for (const char* stage : {"reconstruction", "finetune", "motion", "export"}) {
      const double t = j.at(key).at(stage).get<double>();
      EXPECT_GE(t, 0) << key << " " << stage;
      sum += t;
    }
    EXPECT_GT(total, 0) << key;
    EXPECT_NEAR(sum, total, 1e-6 + 1e-9 * total) << key << ": the stages do not add up to the total";
  }
  for (const auto& file : j.at("files")) EXPECT_TRUE(fs::exists(o.out_dir / file.get<std::string>())) << file;
  // No temporary file left behind.
  for (const auto& e : fs::recursive_directory_iterator(o.out_dir))
    EXPECT_EQ(e.path().filename().string().find(".tmp"), std::string::npos) << e.path();
}

TEST(Animate, FinetuneLowersTheRgbLossAndChangesOnlyTexture) {
  train::LoadedModel m = train::load_model(tiny_run());
  const Images im = synthetic_image();
  const int S = m.model->config().render.image_size;
  infer::ImageFrame frame = infer::load_image_frame({im.rgb, im.mask, im.feat, std::nullopt}, S);
  ASSERT_TRUE(frame.has_mask);
  const infer::ImageReconstruction r = infer::reconstruct_image(*m.model, m.iter, frame.batch);
  const double before = infer::texture_rgb_loss(*m.model, r, frame.batch);
  std::map<std::string, std::vector<real>> values;
  for (const Param& p : m.model->params()) values[p.name()].assign(p.values().begin(), p.values().end());

  const infer::FinetuneResult ft = infer::finetune_texture(*m.model, r, frame.batch, 40, 1e-2);
  ASSERT_GT(ft.pixels, 0) << "the reconstruction covers no pixel of the mask";
  EXPECT_EQ(ft.iterations, 40);
  EXPECT_NEAR(ft.loss_before, before, 1e-6 * std::max(1.0, before));
  EXPECT_LT(ft.loss_after, 0.9 * ft.loss_before);
  EXPECT_NEAR(infer::texture_rgb_loss(*m.model, r, frame.batch), ft.loss_after, 1e-6);

  int texture_changed = 0;
  for (const Param& p : m.model->params()) {
    const std::vector<real>& old = values.at(p.name());
    const bool same = std::equal(old.begin(), old.end(), p.values().begin());
    if (ParamStore::name_has_prefix(p.name(), "texture"))
      texture_changed += !same;
    else
      EXPECT_TRUE(same) << p.name() << " changed";
    EXPECT_FALSE(p.frozen()) << p.name() << " left frozen";
  }
  EXPECT_GT(texture_changed, 0);

  // Through animate: the report carries the same before / after measure.
  infer::AnimateOptions o;
  o.out_dir = scratch() / "out_finetune";
  o.finetune = 10;
  o.video_size = 32;
  o.turntable_frames = 0;
  const infer::AnimateReport rep =
      infer::animate(*m.model, m.iter, {im.rgb, im.mask, std::nullopt, std::nullopt}, o, [](const std::string&) {});
  EXPECT_EQ(rep.finetune.iterations, 10);
  EXPECT_LT(rep.finetune.loss_after, rep.finetune.loss_before);
  const nlohmann::json j = read_json(o.out_dir / "animate.json");
  EXPECT_EQ(j.at("finetune").at("iterations").get<int>(), 10);
  EXPECT_LT(j["finetune"]["rgb_loss_after"].get<double>(), j["finetune"]["rgb_loss_before"].get<double>());
}

TEST(Animate, EstimatesTheMaskFromItsOwnReconstructionWithoutOne) {
  train::LoadedModel m = train::load_model(tiny_run());
  const Images im = synthetic_image();
  const int S = m.model->config().render.image_size;
  infer::ImageFrame frame = infer::load_image_frame({im.rgb, std::nullopt, std::nullopt, std::nullopt}, S);
  EXPECT_FALSE(frame.has_mask);
  const infer::ImageReconstruction r = infer::reconstruct_image(*m.model, m.iter, frame.batch);
  infer::use_rendered_mask(frame.batch, r);
  int64_t fg = 0, expected = 0;
  for (int64_t i = 0; i < frame.batch.mask.numel(); ++i) {
    EXPECT_TRUE(frame.batch.mask[i] == 0 || frame.batch.mask[i] == 1);
    fg += frame.batch.mask[i] > 0;
    expected += r.mask[i] > real(0.5);
  }
  EXPECT_EQ(fg, expected);
  EXPECT_GT(fg, 0);

  infer::AnimateOptions o;
  o.out_dir = scratch() / "out_nomask";
  o.video_size = 32;
  o.finetune = 3;
  std::vector<std::string> notes;
  const infer::AnimateReport rep = infer::animate(*m.model, m.iter, {im.rgb, std::nullopt, std::nullopt, std::nullopt},
                                                  o, [&](const std::string& s) { notes.push_back(s); });
  EXPECT_EQ(rep.mask_source, "estimated");
  EXPECT_GT(rep.finetune.pixels, 0);
  bool said = false;
  for (const auto& n : notes) said |= n.find("estimated the mask") != std::string::npos;
  EXPECT_TRUE(said) << "animate did not say that it estimated the mask";
  EXPECT_EQ(read_json(o.out_dir / "animate.json").at("mask_source"), "estimated");
}

TEST(Animate, NeutralFeaturesWhenThereAreNoneAndSaysSo) {
  train::LoadedModel m = train::load_model(tiny_run());
  const Images im = synthetic_image();
  const fs::path lone = scratch() / "lone" / "photo.png";
  fs::create_directories(lone.parent_path());
  fs::copy_file(im.rgb, lone, fs::copy_options::overwrite_existing);
  const infer::ImageFrame f = infer::load_image_frame({lone, std::nullopt, std::nullopt, std::nullopt}, 32);
  EXPECT_EQ(f.features_source, "neutral");
  for (int64_t i = 0; i < f.batch.feat.numel(); ++i) ASSERT_NEAR(f.batch.feat[i], 127.0 / 255.0, 1e-6);
  const infer::ImageFrame g = infer::load_image_frame({im.rgb, std::nullopt, im.feat, std::nullopt}, 32);
  EXPECT_EQ(g.features_source, "file");
  double spread = 0;
  for (int64_t i = 0; i < g.batch.feat.numel(); ++i)
    spread = std::max(spread, std::abs(double(g.batch.feat[i]) - 127.0 / 255.0));
  EXPECT_GT(spread, 0.1);
}

TEST(Animate, ABoxCropsImageMaskAndFeaturesAlike) {
  const Images im = synthetic_image();
  // A 32x32 box at (16, 8) of the 64x64 image, at the tiny model's size 32: no resampling, so
  // the frame holds the crop's bytes exactly, and the features' tiles are cropped the same way.
  const infer::ImageFrame f =
      infer::load_image_frame({im.rgb, im.mask, im.feat, std::array<double, 4>{16, 8, 32, 32}}, 32);
  const cv::Mat rgb = data::read_image_rgb(im.rgb), mask = data::read_image_grey(im.mask);
  const cv::Mat tiles = data::read_image_rgb(im.feat);
  for (int y = 0; y < 32; ++y)
    for (int x = 0; x < 32; ++x) {
      const int64_t i = int64_t(y) * 32 + x;
      for (int c = 0; c < 3; ++c)
        ASSERT_NEAR(f.batch.rgb[i * 3 + c], rgb.at<cv::Vec3b>(y + 8, x + 16)[c] / 255.0, 1e-6) << x << "," << y;
      ASSERT_NEAR(f.batch.mask[i], mask.at<uint8_t>(y + 8, x + 16) / 255.0, 1e-6);
      for (int k = 0; k < 16; ++k)
        ASSERT_NEAR(f.batch.feat[i * 16 + k], tiles.at<cv::Vec3b>(y + 8, (k / 3) * kImage + x + 16)[k % 3] / 255.0,
                    1e-6);
    }
  // A box reaching past the image reads black there.
  const infer::ImageFrame g =
      infer::load_image_frame({im.rgb, std::nullopt, std::nullopt, std::array<double, 4>{48, 0, 32, 32}}, 32);
  EXPECT_EQ(g.batch.rgb[(5 * 32 + 31) * 3], 0);
  EXPECT_GT(g.batch.rgb[(5 * 32 + 0) * 3], 0);
  EXPECT_NE(error_of([&] {
              infer::load_image_frame({im.rgb, {}, {}, std::array<double, 4>{0, 0, 0, 10}}, 32);
            }).find("box"),
            std::string::npos);
}

TEST(Animate, BadInputsAreErrorsNamingTheFile) {
  train::LoadedModel m = train::load_model(tiny_run());
  const Images im = synthetic_image();
  const fs::path bad = scratch() / "bad";
  fs::create_directories(bad);
  const fs::path missing = bad / "missing_rgb.png", corrupt = bad / "corrupt_rgb.png", small = bad / "small_mask.png";
  {
    std::ofstream out(corrupt, std::ios::binary);
    out << "\x89PNG\r\n\x1a\n this is not a png";
  }
  data::write_image_atomic(small, cv::Mat(20, 30, CV_8UC1, cv::Scalar(255)));
  infer::AnimateOptions o;
  o.out_dir = bad / "out";
  auto quiet = [](const std::string&) {};
  EXPECT_NE(error_of([&] {
              infer::animate(*m.model, m.iter, {missing, {}, {}, {}}, o, quiet);
            }).find(missing.string()),
            std::string::npos);
  EXPECT_NE(error_of([&] {
              infer::animate(*m.model, m.iter, {corrupt, {}, {}, {}}, o, quiet);
            }).find(corrupt.string()),
            std::string::npos);
  EXPECT_NE(error_of([&] {
              infer::animate(*m.model, m.iter, {im.rgb, small, {}, {}}, o, quiet);
            }).find(small.string()),
            std::string::npos);
  EXPECT_NE(error_of([&] {
              infer::animate(*m.model, m.iter, {im.rgb, corrupt, {}, {}}, o, quiet);
            }).find(corrupt.string()),
            std::string::npos);
  EXPECT_NE(error_of([&] {
              infer::animate(*m.model, m.iter, {im.rgb, {}, im.rgb, {}}, o, quiet);
            }).find(im.rgb.string()),
            std::string::npos);  // an RGB image is no feat16 map
  EXPECT_FALSE(fs::exists(o.out_dir / "animate.json"));

  // The CLI maps them to exit status 2 and names the file.
  const std::string base = "animate --model " + tiny_run().string() + " --out " + (bad / "cli_out").string();
  std::string err;
  EXPECT_EQ(run_pony(base + " --image " + missing.string(), err), 2);
  EXPECT_NE(err.find(missing.string()), std::string::npos) << err;
  EXPECT_EQ(run_pony(base + " --image " + corrupt.string(), err), 2);
  EXPECT_NE(err.find(corrupt.string()), std::string::npos) << err;
  EXPECT_EQ(run_pony(base + " --image " + im.rgb.string() + " --mask " + small.string(), err), 2);
  EXPECT_NE(err.find(small.string()), std::string::npos) << err;
  EXPECT_FALSE(fs::exists(bad / "cli_out" / "animate.json"));
  // And a good run through the CLI exits 0 with every file.
  EXPECT_EQ(run_pony(base + " --image " + im.rgb.string() + " --size 32 --frames 3", err), 0) << err;
  EXPECT_TRUE(fs::exists(bad / "cli_out" / "animation.glb"));
  EXPECT_TRUE(fs::exists(bad / "cli_out" / "animation.mp4"));
  EXPECT_TRUE(fs::exists(bad / "cli_out" / "frames" / "frame_0002.png"));
  EXPECT_NE(err.find("estimated the mask"), std::string::npos) << err;
}

TEST(VideoWriter, WritesAllFramesOrRefusesBadOnes) {
  std::vector<cv::Mat> frames;
  for (int i = 0; i < 7; ++i) frames.emplace_back(32, 48, CV_8UC3, cv::Scalar(30 * i, 100, 200 - 20 * i));
  const fs::path p = scratch() / "video" / "v.mp4";
  fs::create_directories(p.parent_path());
  const infer::VideoInfo info = infer::write_mp4(p, frames, 10);
  EXPECT_EQ(info.frames, 7);
  cv::VideoCapture c(p.string());
  int n = 0;
  cv::Mat f;
  while (c.read(f)) ++n;
  EXPECT_EQ(n, 7);
  std::vector<cv::Mat> odd{cv::Mat(31, 32, CV_8UC3, cv::Scalar::all(0))};
  EXPECT_THROW(infer::write_mp4(scratch() / "video" / "odd.mp4", odd, 10), Error);
  std::vector<cv::Mat> mixed{frames[0], cv::Mat(16, 16, CV_8UC3, cv::Scalar::all(0))};
  EXPECT_THROW(infer::write_mp4(scratch() / "video" / "mixed.mp4", mixed, 10), Error);
  EXPECT_FALSE(fs::exists(scratch() / "video" / "odd.mp4"));
  EXPECT_THROW(infer::write_mp4(scratch() / "video" / "none.mp4", {}, 10), Error);
}
