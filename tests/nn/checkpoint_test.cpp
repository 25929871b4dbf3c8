// checkpoint_test.cpp: checkpoint round trips are bit-exact (parameters, Adam state, iteration,
// RNG state, config) and continue training identically; mismatches are reported by name.
#include <gtest/gtest.h>

#include <signal.h>
#include <sys/resource.h>

#include <bit>
#include <cstring>
#include <string>

#include "nn/checkpoint.h"
#include "nn/safetensors.h"
#include "tests/common/temp_dir.h"
#include "error_of.h"

namespace pony {
namespace {

using test::TempDir;

using test::error_of;

bool same_bits(std::span<const real> a, std::span<const real> b) {
  return a.size() == b.size() && std::memcmp(a.data(), b.data(), a.size_bytes()) == 0;
}

// A small model: the same structure, values from `seed`.
void build(ParamStore& store, uint64_t seed, int64_t head_out = 3) {
  Rng rng(seed);
  ParamScope enc = store.scope("enc");
  enc.add("fc1.weight", Shape{4, 5}, init::normal(rng, real(0.3)));
  enc.add("fc1.bias", Shape{4}, init::uniform(rng, real(-1), real(1)));
  store.add("head.weight", Shape{head_out, 4}, init::normal(rng, real(0.3)));
  store.add("head.scale", Shape{}, init::constant(real(1.5)));
  store.finalize();
}

void train_steps(ParamStore& store, Adam& opt, Rng& rng, int steps) {
  for (int s = 0; s < steps; ++s) {
    for (real& g : store.grads()) g = static_cast<real>(rng.normal());
    opt.step();
  }
}

const char* kConfig = R"({"preset": "tiny", "lr": 1e-3, "note": "quotes \" newline \n unicode é"})";

TEST(Checkpoint, RoundTripIsBitExactAndTrainingContinuesIdentically) {
  TempDir dir;
  const std::string path = dir.file("ckpt.safetensors");
  ParamStore a;
  build(a, 1);
  a.freeze("head.scale");
  AdamW opt_a(a, {.lr = 0.01}, {{"head", 0.05, std::nullopt}});
  Rng rng(99);
  train_steps(a, opt_a, rng, 3);
  rng.set_state(std::array<uint64_t, 4>{0xffffffffffffffffull, 0, 0x0123456789abcdefull, 42});
  save_checkpoint(path, a, &opt_a, 1234, rng, kConfig);
  EXPECT_EQ(dir.list(), std::vector<std::string>{"ckpt.safetensors"});

  ParamStore b;
  build(b, 2);  // different values, same structure
  b.freeze("head.scale");
  AdamW opt_b(b, {.lr = 0.01}, {{"head", 0.05, std::nullopt}});
  Rng rng_b(5);
  const CheckpointState st = load_checkpoint(path, b, &opt_b, &rng_b);
  EXPECT_EQ(st.iteration, 1234);
  EXPECT_EQ(st.config, kConfig);
  EXPECT_EQ(st.rng_state, (std::array<uint64_t, 4>{0xffffffffffffffffull, 0, 0x0123456789abcdefull, 42}));
  for (int i = 0; i < 4; ++i) EXPECT_EQ(rng_b.state()[i], rng.state()[i]);
  for (const Param& p : a) {
    const Param& q = b.get(p.name());
    EXPECT_TRUE(same_bits(p.values(), q.values())) << p.name();
    EXPECT_TRUE(same_bits(opt_a.exp_avg(p.name()), opt_b.exp_avg(p.name()))) << p.name();
    EXPECT_TRUE(same_bits(opt_a.exp_avg_sq(p.name()), opt_b.exp_avg_sq(p.name()))) << p.name();
    EXPECT_EQ(opt_a.step_count(p.name()), opt_b.step_count(p.name())) << p.name();
  }
  EXPECT_EQ(opt_b.step_count("enc.fc1.weight"), 3);
  EXPECT_EQ(opt_b.step_count("head.scale"), 0);  // frozen throughout

  // Same state, same gradients: the next steps give the same bits.
  train_steps(a, opt_a, rng, 2);
  train_steps(b, opt_b, rng_b, 2);
  EXPECT_TRUE(same_bits(a.values(), b.values()));

  const CheckpointState meta = read_checkpoint_state(path);
  EXPECT_EQ(meta.iteration, 1234);
  EXPECT_EQ(meta.config, kConfig);
}

TEST(Checkpoint, ParametersOnlyAndMetadataLayout) {
  TempDir dir;
  const std::string path = dir.file("p.safetensors");
  ParamStore a;
  build(a, 1);
  save_checkpoint(path, a, nullptr, 0, Rng(3), "{}");
  const SafeTensors st = SafeTensors::load(path);
  EXPECT_EQ(st.metadata("format"), "ponymation.checkpoint");
  EXPECT_EQ(st.metadata("iteration"), "0");
  EXPECT_EQ(st.metadata("rng_state").size(), 67u);
  EXPECT_EQ(st.entries().size(), 4u);
  EXPECT_TRUE(st.contains("enc.fc1.weight"));
  EXPECT_FALSE(st.contains("optim.exp_avg.enc.fc1.weight"));

  ParamStore b;
  build(b, 2);
  load_checkpoint(path, b);
  EXPECT_TRUE(same_bits(a.values(), b.values()));
  // Asking for optimizer state that the file does not hold is an error.
  Adam opt(b);
  EXPECT_NE(error_of([&] { load_checkpoint(path, b, &opt); }).find("no optimizer state"), std::string::npos);
}

TEST(Checkpoint, OptimizerStateIsStoredByParameterName) {
  TempDir dir;
  const std::string path = dir.file("o.safetensors");
  ParamStore a;
  build(a, 1);
  Adam opt(a);
  Rng rng(1);
  train_steps(a, opt, rng, 1);
  save_checkpoint(path, a, &opt, 1, rng, "{}");
  const SafeTensors st = SafeTensors::load(path);
  EXPECT_EQ(st.metadata("optim"), "adam");
  EXPECT_TRUE(st.contains("optim.exp_avg.enc.fc1.bias"));
  EXPECT_TRUE(st.contains("optim.exp_avg_sq.head.weight"));
  EXPECT_EQ(st.tensor("optim.exp_avg.head.scale")[0], opt.exp_avg("head.scale")[0]);
  EXPECT_NE(st.metadata("optim.steps").find("\"enc.fc1.weight\":1"), std::string::npos);
}

TEST(Checkpoint, MismatchesAreReportedByNameAndNothingChanges) {
  TempDir dir;
  const std::string path = dir.file("m.safetensors");
  ParamStore a;
  build(a, 1, /*head_out=*/3);
  Adam opt_a(a);
  save_checkpoint(path, a, &opt_a, 7, Rng(1), "{}");

  ParamStore b;
  build(b, 2, /*head_out=*/5);  // head.weight [5, 4] instead of [3, 4]
  const std::vector<real> before(b.values().begin(), b.values().end());
  Adam opt_b(b);
  const std::string e = error_of([&] { load_checkpoint(path, b, &opt_b); });
  EXPECT_NE(e.find("checkpoint '" + path + "'"), std::string::npos) << e;
  EXPECT_NE(e.find("parameter 'head.weight' has shape [3, 4] in the file, [5, 4] in the model"), std::string::npos)
      << e;
  EXPECT_NE(e.find("optimizer tensor 'optim.exp_avg.head.weight' has shape [3, 4]"), std::string::npos) << e;
  EXPECT_EQ(e.find("enc.fc1"), std::string::npos) << "matching parameters are not reported: " << e;
  EXPECT_TRUE(std::equal(before.begin(), before.end(), b.values().begin())) << "a failed load changed the model";

  // Missing and unexpected parameters.
  ParamStore c;
  c.add("enc.fc1.weight", Shape{4, 5});
  c.add("enc.fc1.bias", Shape{4});
  c.add("head.weight", Shape{3, 4});
  c.add("extra", Shape{2});
  c.finalize();
  const std::string e2 = error_of([&] { load_checkpoint(path, c); });
  EXPECT_NE(e2.find("parameter 'extra' is missing from the file"), std::string::npos) << e2;
  EXPECT_NE(e2.find("tensor 'head.scale' in the file is not a parameter of the model"), std::string::npos) << e2;
}

TEST(Checkpoint, RejectsFilesThatAreNotCheckpoints) {
  TempDir dir;
  const std::string path = dir.file("plain.safetensors");
  SafeTensorsWriter w;
  const Tensor t(Shape{2});
  w.add("x", t);
  w.write(path);
  ParamStore s;
  s.add("x", Shape{2});
  s.finalize();
  EXPECT_NE(error_of([&] { load_checkpoint(path, s); }).find("not a ponymation checkpoint"), std::string::npos);

  ParamStore r;
  r.add("optim.x", Shape{1});
  r.finalize();
  EXPECT_NE(error_of([&] { save_checkpoint(dir.file("r.safetensors"), r, nullptr, 0, Rng(0), "{}"); })
                .find("reserved prefix"),
            std::string::npos);
}

TEST(Checkpoint, FailedSaveKeepsThePreviousCheckpoint) {
  TempDir dir;
  const std::string path = dir.file("c.safetensors");
  ParamStore small;
  build(small, 1);
  save_checkpoint(path, small, nullptr, 1, Rng(0), "{\"v\": 1}");
  ParamStore big;
  big.add("w", Shape{1 << 18});
  big.finalize();
  // A file-size limit makes the write fail part-way (EFBIG), as a full disk would.
  struct rlimit saved;
  ASSERT_EQ(getrlimit(RLIMIT_FSIZE, &saved), 0);
  auto old_handler = signal(SIGXFSZ, SIG_IGN);
  struct rlimit lim = saved;
  lim.rlim_cur = 64 * 1024;
  ASSERT_EQ(setrlimit(RLIMIT_FSIZE, &lim), 0);
  const std::string e = error_of([&] { save_checkpoint(path, big, nullptr, 2, Rng(0), "{}"); });
  setrlimit(RLIMIT_FSIZE, &saved);
  signal(SIGXFSZ, old_handler);
  EXPECT_NE(e.find("write failed"), std::string::npos) << e;
  const CheckpointState st = read_checkpoint_state(path);
  EXPECT_EQ(st.iteration, 1);
  EXPECT_EQ(st.config, "{\"v\": 1}");
  EXPECT_EQ(dir.list(), std::vector<std::string>{"c.safetensors"});
}

}  // namespace
}  // namespace pony
