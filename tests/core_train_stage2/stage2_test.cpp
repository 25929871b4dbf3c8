// stage2_test.cpp: stage 2 (core/train/stage2_model.h) on the tiny preset and a tiny procedural
// dataset: a short pretrain + stage 1 writes the stage-1 checkpoint once per suite; stage 2 starts
// from it (the VAE at its seeded values), its loss falls, its cached inputs equal freshly computed
// ones (and the teacher equals stage 1's own angles), a resume in the middle is bit-identical,
// load_model sees the VAE, the rendering losses (vae.render_losses) alone give the VAE a gradient;
// load_checkpoint's allow_missing_prefixes on a hand-made store.
#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <functional>
#include <span>

#include "autodiff/error.h"
#include "core/config/run_config.h"
#include "core/data/clip_loader.h"
#include "core/data/dataset_scan.h"
#include "core/synth/synth.h"
#include "core/train/checkpoints.h"
#include "core/train/phase_driver.h"
#include "core/train/ponymation_step.h"
#include "core/train/predict_frames.h"
#include "core/train/run_dir.h"
#include "core/train/stack_clips.h"
#include "core/train/stage2_model.h"
#include "nn/checkpoint.h"

namespace fs = std::filesystem;
using namespace pony;

namespace {

std::string error_of(const std::function<void()>& f) {
  try {
    f();
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

bool same_bits(std::span<const real> a, std::span<const real> b) {
  return a.size() == b.size() && std::memcmp(a.data(), b.data(), a.size_bytes()) == 0;
}

config::RunConfig stage2_config() {
  config::RunConfig c = config::preset_config("tiny");
  // Past the articulation gate (8) by the end of stage 1, so the teacher has angles; before the
  // deformation gate (16), so stage 1's instance mesh is the base mesh and its angles can be
  // compared with the cached teacher exactly.
  c.train.pretrain.iterations = 10;
  c.train.stage1.iterations = 2;
  c.train.stage2.iterations = 120;
  c.train.stage2.batch = 4;
  c.train.stage2.frames = 4;
  c.train.stage2.lr = 3e-3;
  c.train.checkpoint_every = 100;
  c.train.vis_every = 1000;
  c.train.log_every = 1;
  c.train.seed = 5;
  return c;
}

train::RunPhaseOptions quiet(const std::string& phase, int64_t begin) {
  train::RunPhaseOptions ro;
  ro.phase = phase;
  ro.phase_begin = begin;
  ro.resume = begin > 0;
  ro.progress = data::Progress::Mode::kQuiet;
  ro.handle_sigint = false;
  ro.on_message = [](const std::string&) {};
  return ro;
}

class Stage2 : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    root_ = fs::temp_directory_path() / ("pony_stage2_" + std::to_string(getpid()));
    fs::remove_all(root_);
    fs::create_directories(root_);
    data::run_synth(data::synth_options_from_strings({{"sequences", "2"},
                                                      {"test-sequences", "0"},
                                                      {"assets", "1"},
                                                      {"frames", "6"},
                                                      {"size", "32"},
                                                      {"seed", "4"},
                                                      {"clips", "walk"},
                                                      {"out", (root_ / "data").string()},
                                                      {"quiet", "1"}}));
    const config::RunConfig cfg = stage2_config();
    const data::DatasetIndex index = data::scan_dataset(root_ / "data", "train", {});
    train::RunDir run = train::RunDir::create(root_ / "stage1", config::to_json(cfg));
    train::PonymationModel model(cfg, false);
    train::TrainState state;
    state.rng = Rng(cfg.train.seed);
    int64_t begin = 0;
    for (auto [name, phase] : {std::pair{"pretrain", &cfg.train.pretrain}, std::pair{"stage1", &cfg.train.stage1}}) {
      data::ClipLoader loader(index, train::phase_loader_options(*phase, cfg.train, cfg.render.image_size));
      train::run_phase(model, loader, *phase, cfg.train, run, state, quiet(name, begin));
      begin += phase->iterations;
    }
  }
  static void TearDownTestSuite() { fs::remove_all(root_); }

  void SetUp() override { train::clear_stop_request(); }

  // A copy of the stage-1 run, so every test starts stage 2 from the same checkpoint.
  fs::path fresh_run(const std::string& name) const {
    const fs::path dst = root_ / name;
    fs::remove_all(dst);
    fs::copy(root_ / "stage1", dst, fs::copy_options::recursive | fs::copy_options::copy_symlinks);
    return dst;
  }
  data::DatasetIndex index() const { return data::scan_dataset(root_ / "data", "train", {}); }
  static int64_t stage2_begin(const config::RunConfig& c) { return c.train.pretrain.iterations + c.train.stage1.iterations; }

  // Runs stage 2 on the run in `dir` (resuming from its latest checkpoint), at most max_steps steps.
  train::PhaseOutcome run_stage2(train::Stage2Model& model, const fs::path& dir, const config::RunConfig& cfg,
                                 int64_t max_steps = -1) const {
    train::RunDir run = train::RunDir::resume(dir, config::to_json(cfg));
    train::TrainState state;
    state.rng = Rng(cfg.train.seed);
    data::LoaderOptions lo = train::phase_loader_options(cfg.train.stage2, cfg.train, cfg.render.image_size);
    lo.threads = 0;
    const data::DatasetIndex idx = index();
    data::ClipLoader loader(idx, lo);
    train::RunPhaseOptions ro = quiet("stage2", stage2_begin(cfg));
    ro.max_steps = max_steps;
    return train::run_phase(model, loader, cfg.train.stage2, cfg.train, run, state, ro);
  }

  static fs::path root_;
};
fs::path Stage2::root_;

TEST_F(Stage2, StartsFromTheStage1CheckpointAndTheLossFalls) {
  const config::RunConfig cfg = stage2_config();
  const fs::path dir = fresh_run("falls");
  train::Stage2Model model(cfg, index());
  // The VAE's seeded values before the run: a stage-1 checkpoint must leave them as they are.
  std::vector<real> vae_init;
  for (Param* p : model.params().under("vae")) vae_init.insert(vae_init.end(), p->values().begin(), p->values().end());
  const train::LoadedModel s1 = train::load_model(dir);
  ASSERT_FALSE(s1.model->has_vae());
  train::PonymationModel& stage1 = *s1.model;

  const train::PhaseOutcome o = run_stage2(model, dir, cfg);
  ASSERT_TRUE(o.finished);
  EXPECT_EQ(o.resumed_from, stage2_begin(cfg));
  EXPECT_EQ(o.steps, cfg.train.stage2.iterations);
  EXPECT_EQ(o.skipped, 0);
  // The reconstruction is the stage-1 checkpoint's and did not move; the VAE did.
  for (const Param& p : stage1.params()) {
    const Param* q = model.params().find(p.name());
    ASSERT_NE(q, nullptr) << p.name();
    EXPECT_TRUE(same_bits(p.values(), q->values())) << p.name() << " changed in stage 2";
  }
  std::vector<real> vae_after;
  for (Param* p : model.params().under("vae")) vae_after.insert(vae_after.end(), p->values().begin(), p->values().end());
  EXPECT_FALSE(same_bits(vae_init, vae_after));

  const auto log = train::read_log(dir / "log.jsonl");
  std::vector<double> teacher, total;
  for (const auto& r : log)
    if (r.phase == "stage2")
      for (const auto& [name, v] : r.losses) {
        if (name == "teacher") teacher.push_back(v);
        if (name == "total") total.push_back(v);
      }
  ASSERT_EQ(teacher.size(), size_t(cfg.train.stage2.iterations));
  auto mean = [](const std::vector<double>& v, size_t a, size_t b) {
    double s = 0;
    for (size_t i = a; i < b; ++i) s += v[i];
    return s / double(b - a);
  };
  // The error of predicting zero angles, from the cached teacher.
  const Tensor& t = model.cache().teacher;
  double zero_mse = 0;
  for (int64_t i = 0; i < t.numel(); ++i) zero_mse += double(t[i]) * t[i];
  zero_mse /= double(t.numel());
  const double first = mean(teacher, 0, 5), last = mean(teacher, teacher.size() - 5, teacher.size());
  std::printf("stage 2 teacher MSE %.6f -> %.6f (zero angles: %.6f), total %.5f -> %.5f\n", first, last, zero_mse,
              mean(total, 0, 5), mean(total, total.size() - 5, total.size()));
  EXPECT_LT(last, 0.5 * first);
  EXPECT_LT(last, zero_mse);
  EXPECT_LT(mean(total, total.size() - 5, total.size()), 0.5 * mean(total, 0, 5));

  // The final checkpoint loads as a model with the VAE, holding the trained values.
  const train::LoadedModel lm = train::load_model(dir);
  EXPECT_TRUE(lm.model->has_vae());
  EXPECT_EQ(lm.iter, stage2_begin(cfg) + cfg.train.stage2.iterations);
  for (Param* p : model.params().under("vae")) {
    const Param* q = lm.model->params().find(p->name());
    ASSERT_NE(q, nullptr) << p->name();
    EXPECT_TRUE(same_bits(p->values(), q->values())) << p->name();
  }
  // A stage-1 checkpoint does not make a VAE model.
  EXPECT_FALSE(train::load_model(root_ / "stage1").model->has_vae());
}

TEST_F(Stage2, CachedInputsEqualFreshOnesAndTheTeacherIsStage1sPrediction) {
  const config::RunConfig cfg = stage2_config();
  const fs::path dir = fresh_run("cache");
  train::Stage2Model model(cfg, index());
  load_checkpoint(train::resolve_checkpoint(dir).string(), model.params(), nullptr, nullptr, {"vae"});
  const int64_t iter = stage2_begin(cfg);
  model.build_cache(iter, /*flip=*/true, /*frames_per_pass=*/5);
  const train::Stage2Cache& c = model.cache();
  ASSERT_EQ(c.orientations, 2);
  const data::DatasetIndex idx = index();
  ASSERT_EQ(c.length.size(), idx.sequences.size());
  const int64_t frames = int64_t(idx.sequences[0].frames.size() + idx.sequences[1].frames.size());
  ASSERT_EQ(c.bone_inputs.shape()[0], 2 * frames);
  const int64_t J = c.bone_inputs.shape()[1], In = c.bone_inputs.shape()[2];
  EXPECT_EQ(J, 20);
  EXPECT_EQ(In, cfg.encoder.feature_dim + cfg.encoder.token_dim + 9 * (1 + 2 * cfg.articulation.position_frequencies));

  // Fresh: one frame at a time through the clip loader (another load path, batch of one).
  data::LoaderOptions lo = train::phase_loader_options(cfg.train.stage2, cfg.train, cfg.render.image_size);
  lo.frames = 1;
  const Tensor rest = train::base_rest_bones(model.model(), iter);
  int checked = 0;
  for (size_t s = 0; s < idx.sequences.size(); ++s)
    for (int f : {0, 3}) {
      for (int o = 0; o < 2; ++o) {
        const data::Clip clip = data::load_clip(idx, data::Sample{s, f}, lo, o == 1);
        ASSERT_EQ(clip.first_frame, f);
        const FrameBatch fb = train::stack_clips({clip});
        const train::Stage2Inputs fresh = train::stage2_inputs(model.model(), fb, rest, iter);
        const int64_t row = c.row(o, s, f);
        EXPECT_TRUE(same_bits(fresh.bone_inputs.values(),
                              c.bone_inputs.values().subspan(size_t(row * J * In), size_t(J * In))))
            << "bone inputs of sequence " << s << " frame " << f << " orientation " << o;
        EXPECT_TRUE(same_bits(fresh.teacher.values(), c.teacher.values().subspan(size_t(row * J * 3), size_t(J * 3))))
            << "teacher of sequence " << s << " frame " << f << " orientation " << o;
        // Stage 1's own forward pass on that frame (no deformation yet, so its skeleton is the
        // base mesh's) predicts the same angles.
        if (o == 0) {
          Tape tape;
          NoGradGuard ng;
          const train::Reconstruction r = model.model().reconstruct(tape, fb, iter, false);
          const Tensor a = r.meshes.angles.value();
          ASSERT_EQ(a.numel(), J * 3);
          for (int64_t i = 0; i < J * 3; ++i)
            EXPECT_NEAR(a[i], c.teacher[row * J * 3 + i], 1e-6) << "sequence " << s << " frame " << f << " value " << i;
        }
        ++checked;
      }
    }
  EXPECT_EQ(checked, 8);
  // The mirrored frame is not the same input.
  EXPECT_FALSE(same_bits(c.bone_inputs.values().subspan(size_t(c.row(0, 0, 0) * J * In), size_t(J * In)),
                         c.bone_inputs.values().subspan(size_t(c.row(1, 0, 0) * J * In), size_t(J * In))));
}

TEST_F(Stage2, ResumeInTheMiddleIsBitIdentical) {
  config::RunConfig cfg = stage2_config();
  cfg.train.stage2.iterations = 12;
  const fs::path a = fresh_run("whole"), b = fresh_run("split");
  train::Stage2Model whole(cfg, index());
  ASSERT_TRUE(run_stage2(whole, a, cfg).finished);

  {
    train::Stage2Model first(cfg, index());
    const train::PhaseOutcome o = run_stage2(first, b, cfg, 5);
    EXPECT_FALSE(o.finished);
    EXPECT_EQ(o.iter, stage2_begin(cfg) + 5);
  }
  train::Stage2Model second(cfg, index());
  const train::PhaseOutcome o = run_stage2(second, b, cfg);
  EXPECT_TRUE(o.finished);
  EXPECT_EQ(o.resumed_from, stage2_begin(cfg) + 5);
  EXPECT_EQ(o.steps, 7);
  EXPECT_TRUE(same_bits(whole.params().values(), second.params().values()));

  const auto la = train::read_log(a / "log.jsonl"), lb = train::read_log(b / "log.jsonl");
  ASSERT_EQ(la.size(), lb.size());
  for (size_t i = 0; i < la.size(); ++i) {
    ASSERT_EQ(la[i].iter, lb[i].iter);
    ASSERT_EQ(la[i].losses.size(), lb[i].losses.size());
    for (size_t k = 0; k < la[i].losses.size(); ++k)
      EXPECT_EQ(la[i].losses[k].second, lb[i].losses[k].second) << "iteration " << la[i].iter << " " << la[i].losses[k].first;
  }
}

TEST_F(Stage2, WithoutAStage1CheckpointOrWithATrainedReconstructionItStops) {
  config::RunConfig cfg = stage2_config();
  const fs::path empty = root_ / "empty";
  fs::remove_all(empty);
  train::RunDir::create(empty, config::to_json(cfg));
  train::Stage2Model model(cfg, index());
  const std::string e = error_of([&] { run_stage2(model, empty, cfg); });
  EXPECT_NE(e.find("before the phase begins"), std::string::npos) << e;

  config::RunConfig all = stage2_config();
  all.train.stage2.trainable = "vae,articulation";
  const std::string t = error_of([&] { train::Stage2Model m(all, index()); });
  EXPECT_NE(t.find("train.stage2.trainable"), std::string::npos) << t;

}

// vae.render_losses: the paper's Eq. 8. With the teacher, KL and angle regularisers weighted 0,
// the rendering terms alone must give the VAE a gradient (through LBS and the rasterizer); the
// driver then runs it on loaded clips.
TEST_F(Stage2, RenderLossesReachTheVae) {
  config::RunConfig cfg = stage2_config();
  cfg.vae.render_losses = true;
  cfg.loss.teacher = cfg.loss.kld = cfg.loss.arti_reg = cfg.loss.artivel_smooth = 0;
  cfg.train.stage2.iterations = 3;
  cfg.train.stage2.batch = 2;
  const fs::path dir = fresh_run("render");
  train::Stage2Model model(cfg, index());
  EXPECT_TRUE(model.reads_batches());
  load_checkpoint(train::resolve_checkpoint(dir).string(), model.params(), nullptr, nullptr, {"vae"});
  ParamStore& store = model.params();
  store.freeze("");
  store.unfreeze("vae");
  const data::DatasetIndex idx = index();
  data::LoaderOptions lo = train::phase_loader_options(cfg.train.stage2, cfg.train, cfg.render.image_size);
  lo.shuffle = false;
  lo.flip = false;
  data::ClipLoader loader(idx, lo);
  const FrameBatch batch = train::stack_clips({loader.get(0), loader.get(7)});
  Rng rng(1);
  train::StepContext ctx;
  ctx.phase = "stage2";
  ctx.rng = &rng;
  model.set_context(ctx);
  Tape tape;
  store.zero_grad();
  const train::StepResult r = model.step(tape, batch, stage2_begin(cfg));
  ASSERT_TRUE(std::isfinite(double(r.total.item())));
  bool has_mask = false, has_teacher = false;
  for (const auto& [name, v] : r.terms) {
    has_mask |= name == "mask";
    has_teacher |= name == "teacher";
  }
  EXPECT_TRUE(has_mask);
  EXPECT_FALSE(has_teacher) << "a term weighted 0 is skipped";
  tape.backward(r.total);
  double vae_grad = 0, other_grad = 0;
  for (const Param& p : store)
    for (real g : std::span<const real>(p.grad(), size_t(p.numel())))
      (ParamStore::name_has_prefix(p.name(), "vae") ? vae_grad : other_grad) += double(g) * g;
  std::printf("render-only gradient: |g_vae|^2 %.3g, others %.3g\n", vae_grad, other_grad);
  EXPECT_GT(vae_grad, 0);
  EXPECT_TRUE(std::isfinite(vae_grad));
  EXPECT_EQ(other_grad, 0);
  store.unfreeze("");

  // Through the driver, with every weight back, from the stage-1 checkpoint.
  config::RunConfig full = stage2_config();
  full.vae.render_losses = true;
  full.train.stage2.iterations = 3;
  full.train.stage2.batch = 2;
  // A run of its own (the objective is part of the config) holding the stage-1 checkpoints.
  const fs::path dir2 = root_ / "render2";
  fs::remove_all(dir2);
  train::RunDir rd = train::RunDir::create(dir2, config::to_json(full));
  fs::remove_all(rd.checkpoints());
  fs::copy(root_ / "stage1" / "checkpoints", rd.checkpoints(), fs::copy_options::recursive | fs::copy_options::copy_symlinks);
  train::Stage2Model driven(full, index());
  train::TrainState state;
  state.rng = Rng(full.train.seed);
  data::ClipLoader loader2(idx, train::phase_loader_options(full.train.stage2, full.train, full.render.image_size));
  const train::PhaseOutcome o =
      train::run_phase(driven, loader2, full.train.stage2, full.train, rd, state, quiet("stage2", stage2_begin(full)));
  EXPECT_TRUE(o.finished);
  EXPECT_EQ(o.skipped, 0);
  EXPECT_EQ(o.resumed_from, stage2_begin(full));
  const auto log = train::read_log(dir2 / "log.jsonl");
  ASSERT_FALSE(log.empty());
  std::vector<std::string> names;
  for (const auto& [name, v] : log.back().losses) names.push_back(name);
  for (const char* want : {"mask", "rgb", "teacher", "kld"})
    EXPECT_NE(std::find(names.begin(), names.end(), want), names.end()) << want;
}

// load_checkpoint(..., allow_missing_prefixes): only absent parameters under the prefixes keep
// their values; anything else missing, a wrong shape under the prefix, or a name that merely
// starts with the same letters is still reported.
TEST(LoadCheckpoint, AllowMissingPrefixesKeepsOnlyAbsentParametersUnderThem) {
  const fs::path dir = fs::temp_directory_path() / ("pony_stage2_ckpt_" + std::to_string(getpid()));
  fs::create_directories(dir);
  const std::string path = (dir / "a.safetensors").string();
  ParamStore a;
  a.add("enc.w", Shape{2, 3}, init::constant(real(0.5)));
  a.add("vae.shared", Shape{2}, init::constant(real(2)));
  a.finalize();
  save_checkpoint(path, a, nullptr, 3, Rng(1), "{}");

  ParamStore b;
  b.add("enc.w", Shape{2, 3}, init::constant(real(-1)));
  b.add("vae.shared", Shape{2}, init::constant(real(-1)));
  b.add("vae.in.weight", Shape{4}, init::constant(real(7)));
  b.finalize();
  const std::string e = error_of([&] { load_checkpoint(path, b); });
  EXPECT_NE(e.find("parameter 'vae.in.weight' is missing from the file"), std::string::npos) << e;
  EXPECT_EQ(load_checkpoint(path, b, nullptr, nullptr, {"vae"}).iteration, 3);
  EXPECT_EQ(b.find("enc.w")->values()[0], real(0.5));
  EXPECT_EQ(b.find("vae.shared")->values()[1], real(2));  // present in the file: loaded
  EXPECT_EQ(b.find("vae.in.weight")->values()[0], real(7));  // absent: kept
  // With an optimizer the absent parameter's state is not required either (the file has none
  // for any parameter here, so that is still reported for the others).
  Adam opt(b);
  const std::string eo = error_of([&] { load_checkpoint(path, b, &opt, nullptr, {"vae"}); });
  EXPECT_NE(eo.find("no optimizer state"), std::string::npos) << eo;

  ParamStore c;
  c.add("enc.w", Shape{2, 3});
  c.add("vae.shared", Shape{3});  // wrong shape under the prefix
  c.add("vaex.w", Shape{1});      // not under "vae"
  c.add("extra", Shape{1});       // not under any prefix
  c.finalize();
  const std::string e2 = error_of([&] { load_checkpoint(path, c, nullptr, nullptr, {"vae"}); });
  EXPECT_NE(e2.find("'vae.shared' has shape [2] in the file, [3] in the model"), std::string::npos) << e2;
  EXPECT_NE(e2.find("parameter 'vaex.w' is missing"), std::string::npos) << e2;
  EXPECT_NE(e2.find("parameter 'extra' is missing"), std::string::npos) << e2;
  fs::remove_all(dir);
}

}  // namespace
