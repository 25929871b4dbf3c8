// e2e_train_test.cpp: `tiny` trained for a few dozen steps on a procedural dataset made here:
// the losses fall and the rendered mask's IoU with the ground truth rises; a run directory with
// its log, checkpoints, plot and vis images is written; the whole forward is deterministic; the
// mirror-equivariant pose mirrors the reconstruction; the leg-swap hypotheses are wired in.
#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <map>
#include <numeric>

#include "autodiff/tape.h"
#include "core/config/run_config.h"
#include "core/data/clip_loader.h"
#include "core/data/dataset_scan.h"
#include "core/model/encoder.h"
#include "core/model/leg_swap.h"
#include "core/model/losses.h"
#include "core/synth/synth.h"
#include "core/train/phase_driver.h"
#include "core/train/ponymation_step.h"
#include "core/train/stack_clips.h"
#include "tests/common/mirror_width.h"

namespace fs = std::filesystem;
using namespace pony;
using pony::test::mirror_width;

namespace {

struct Scratch {
  fs::path path;
  Scratch() : path(fs::temp_directory_path() / ("pony_e2e_" + std::to_string(getpid()))) {
    fs::remove_all(path);
    fs::create_directories(path);
  }
  ~Scratch() { fs::remove_all(path); }
};

config::RunConfig test_config() {
  config::RunConfig c = config::preset_config("tiny");
  // One animal seen from many frames: a few dozen steps must visibly fit its silhouette.
  c.train.pretrain.iterations = 60;
  c.train.pretrain.batch = 2;
  c.train.pretrain.lr = 1e-3;
  c.train.vis_every = 30;
  c.train.checkpoint_every = 30;
  c.train.log_every = 1;
  c.train.seed = 3;
  return c;
}

// A procedural training set of one animal at 32 pixels (no test split) in `dir`.
void make_dataset(const fs::path& dir, int sequences, int frames, int seed, const char* clips = nullptr) {
  std::map<std::string, std::string> o = {{"sequences", std::to_string(sequences)},
                                          {"test-sequences", "0"},
                                          {"assets", "1"},
                                          {"frames", std::to_string(frames)},
                                          {"size", "32"},
                                          {"seed", std::to_string(seed)},
                                          {"out", dir.string()},
                                          {"quiet", "1"}};
  if (clips) o["clips"] = clips;
  data::run_synth(data::synth_options_from_strings(o));
}

// The dataset's first stage-1 clip, unshuffled and unflipped, as a batch.
FrameBatch first_clip(const fs::path& data, const config::RunConfig& cfg) {
  const data::DatasetIndex index = data::scan_dataset(data, "train", {});
  data::LoaderOptions lo = train::phase_loader_options(cfg.train.stage1, cfg.train, cfg.render.image_size);
  lo.shuffle = false;
  lo.flip = false;
  data::ClipLoader loader(index, lo);
  return train::stack_clips({loader.get(0)});
}

// Mean IoU between the rendered mask (> 0.5) and the ground truth (> 0.9) over a batch.
double mask_iou(train::PonymationModel& model, const FrameBatch& batch, int64_t iter) {
  Tape tape;
  NoGradGuard ng;
  const train::Reconstruction r = model.reconstruct(tape, batch, iter, false);
  const Tensor pred = r.render.mask.value();
  double iou = 0;
  const int64_t hw = int64_t(batch.H) * batch.W;
  for (int64_t n = 0; n < batch.frames(); ++n) {
    int64_t inter = 0, uni = 0;
    for (int64_t p = 0; p < hw; ++p) {
      const bool a = pred[n * hw + p] > 0.5f, b = batch.mask[n * hw + p] > 0.9f;
      inter += a && b;
      uni += a || b;
    }
    iou += uni ? double(inter) / double(uni) : 1.0;
  }
  return iou / double(batch.frames());
}

}  // namespace

TEST(EndToEnd, TinyTrainingFitsTheSilhouette) {
  Scratch dir;
  const fs::path data = dir.path / "data";
  make_dataset(data, 2, 6, 4, "walk");
  const config::RunConfig cfg = test_config();
  const data::DatasetIndex index = data::scan_dataset(data, "train", {});
  train::PonymationModel model(cfg, false);

  // A fixed evaluation batch: the first frames of the dataset, in order.
  data::LoaderOptions eo = train::phase_loader_options(cfg.train.pretrain, cfg.train, cfg.render.image_size);
  eo.shuffle = false;
  eo.flip = false;
  data::ClipLoader eval_loader(index, eo);
  std::vector<data::Clip> clips;
  for (int i = 0; i < 4; ++i) clips.push_back(eval_loader.get(size_t(i) * 3));
  const FrameBatch eval_batch = train::stack_clips(clips);
  const double iou_before = mask_iou(model, eval_batch, 0);

  train::RunDir run = train::RunDir::create(dir.path / "run", config::to_json(cfg));
  train::TrainState state;
  state.rng = Rng(cfg.train.seed);
  data::ClipLoader loader(index, train::phase_loader_options(cfg.train.pretrain, cfg.train, cfg.render.image_size));
  train::RunPhaseOptions ro;
  ro.phase = "pretrain";
  ro.progress = data::Progress::Mode::kQuiet;
  ro.handle_sigint = false;
  const train::PhaseOutcome o = train::run_phase(model, loader, cfg.train.pretrain, cfg.train, run, state, ro);
  ASSERT_TRUE(o.finished);
  EXPECT_EQ(o.skipped, 0);

  const auto log = run.read_log();
  ASSERT_EQ(log.size(), 60u);
  auto mean_of = [&](const std::string& term, size_t from, size_t to) {
    double s = 0;
    for (size_t i = from; i < to; ++i)
      for (const auto& [name, v] : log[i].losses)
        if (name == term) s += v;
    return s / double(to - from);
  };
  // The logged reconstruction terms are plain means over frames (the total carries the 4 p
  // re-weighting, which grows as the viewpoint hypotheses sharpen, so it is not compared).
  for (const char* term : {"mask", "rgb", "feature"}) {
    std::printf("%s %.4f -> %.4f\n", term, mean_of(term, 0, 10), mean_of(term, 50, 60));
    EXPECT_LT(mean_of(term, 50, 60), 0.8 * mean_of(term, 0, 10)) << term;
  }
  const double iou_after = mask_iou(model, eval_batch, o.iter);
  std::printf("mask IoU %.3f -> %.3f\n", iou_before, iou_after);
  EXPECT_GT(iou_after, iou_before + 0.05);

  EXPECT_TRUE(fs::exists(run.plots() / "losses.png"));
  EXPECT_TRUE(fs::exists(run.checkpoints() / "last"));
  EXPECT_FALSE(fs::is_empty(run.vis()));
}

TEST(EndToEnd, ForwardIsDeterministic) {
  Scratch dir;
  const fs::path data = dir.path / "data";
  make_dataset(data, 1, 4, 9);
  const config::RunConfig cfg = test_config();
  const FrameBatch batch = first_clip(data, cfg);
  auto run_once = [&] {
    train::PonymationModel model(cfg, false);
    Tape tape;
    NoGradGuard ng;
    // Past every gate, so that deformation and articulation run too.
    return model.reconstruct(tape, batch, 1000, false).render.rgb.value();
  };
  const Tensor a = run_once(), b = run_once();
  ASSERT_EQ(a.numel(), b.numel());
  for (int64_t i = 0; i < a.numel(); ++i) ASSERT_EQ(a[i], b[i]) << i;
}

TEST(EndToEnd, MirrorEquivariantPoseMirrorsTheReconstruction) {
  // With pose.mirror_equivariant, the mirrored image gets the mirrored camera S w2c S, and (the
  // base shape being symmetric, before articulation and deformation) the mirrored silhouette.
  Scratch dir;
  const fs::path data = dir.path / "data";
  make_dataset(data, 1, 4, 5);
  config::RunConfig cfg = test_config();
  cfg.pose.mirror_equivariant = true;
  // Hypotheses ranked from the start (uniform probabilities would tie every frame to hypothesis
  // 0 by argmax, the image and its mirror alike); no articulation or deformation.
  cfg.schedule.uniform_hypotheses_until = 0;
  cfg.schedule.articulation_iter = cfg.schedule.deform_iter = 1000;
  const FrameBatch batch = first_clip(data, cfg);
  FrameBatch mirrored = batch;
  for (Tensor* t : {&mirrored.rgb, &mirrored.mask, &mirrored.valid, &mirrored.feat}) *t = mirror_width(*t);
  train::PonymationModel model(cfg, false);
  Tape tape;
  NoGradGuard ng;
  const train::Reconstruction a = model.reconstruct(tape, batch, 100, false);
  const train::Reconstruction b = model.reconstruct(tape, mirrored, 100, false);
  const Tensor wa = a.viewpoint.w2c.value(), wb = b.viewpoint.w2c.value();
  for (int64_t n = 0; n < batch.frames(); ++n)
    for (int i = 0; i < 4; ++i)
      for (int j = 0; j < 4; ++j) {
        const double s = (i == 0 ? -1.0 : 1.0) * (j == 0 ? -1.0 : 1.0);
        ASSERT_NEAR(wb[n * 16 + i * 4 + j], s * wa[n * 16 + i * 4 + j], 1e-5) << n << ": " << i << "," << j;
      }
  // The silhouettes agree up to the tet grid's own asymmetry along the mesh outline.
  const Tensor ma = mirror_width(a.render.mask.value()), mb = b.render.mask.value();
  int64_t agree = 0, covered = 0;
  for (int64_t p = 0; p < ma.numel(); ++p) {
    agree += (ma[p] > 0.5f) == (mb[p] > 0.5f);
    covered += ma[p] > 0.5f;
  }
  EXPECT_GT(covered, 0);
  EXPECT_GT(double(agree) / double(ma.numel()), 0.98);
}

TEST(EndToEnd, LegSwapPosesEachFrameWithTheAssignmentItsMaskPrefers) {
  // articulation.leg_swap adds no parameters, so the same seed builds the same model with and
  // without it; with it, each frame's angles are the network's with the chosen pairs swapped, and
  // no frame's mask term is worse than the network's own assignment gives.
  Scratch dir;
  const fs::path data = dir.path / "data";
  make_dataset(data, 1, 4, 7, "walk");
  config::RunConfig cfg = test_config();
  const FrameBatch batch = first_clip(data, cfg);
  train::PonymationModel plain(cfg, false);
  cfg.articulation.leg_swap = true;
  train::PonymationModel swapping(cfg, false);
  Tape tape;
  NoGradGuard ng;
  const int64_t iter = 1000;  // past every gate
  const train::Reconstruction a = plain.reconstruct(tape, batch, iter, false);
  const train::Reconstruction b = swapping.reconstruct(tape, batch, iter, false);
  EXPECT_EQ(a.leg_swaps.numel(), 0);
  const int64_t N = batch.frames();
  ASSERT_EQ(b.leg_swaps.shape(), Shape({N, 2}));
  // This seed's untrained network gets some pair swapped, so the checks below compare different
  // assignments, not only equal ones.
  double swapped = 0;
  for (int64_t i = 0; i < b.leg_swaps.numel(); ++i) swapped += double(b.leg_swaps[i]);
  EXPECT_GT(swapped, 0);
  const Tensor expected = swap_leg_pairs(a.meshes.angles, b.leg_swaps).value(), got = b.meshes.angles.value();
  ASSERT_EQ(expected.numel(), got.numel());
  for (int64_t i = 0; i < got.numel(); ++i) ASSERT_EQ(got[i], expected[i]) << i;
  const Tensor gt = binary_mask(batch.mask);
  const Tensor la = mask_l2_per_frame(a.render.mask, batch.valid, gt).value();
  const Tensor lb = mask_l2_per_frame(b.render.mask, batch.valid, gt).value();
  for (int64_t n = 0; n < N; ++n) EXPECT_LE(lb[n], la[n] + 1e-7) << "frame " << n;
  // A training step logs the fraction of swapped frames per pair.
  train::StepResult step = swapping.step(tape, batch, iter);
  int found = 0;
  for (const auto& [name, v] : step.terms)
    if (name == "leg_swap_front" || name == "leg_swap_hind") {
      ++found;
      EXPECT_GE(v, 0);
      EXPECT_LE(v, 1);
    }
  EXPECT_EQ(found, 2);
}
