// mpi_train_test.cpp: data-parallel `pony train` under `mpirun -np 2` on a tiny procedural
// dataset (tiny preset, PONY_THREADS=1 per rank), compared with one process through the final
// checkpoints' tensors (parameters and Adam moments).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include <sys/wait.h>
#include <unistd.h>

#include "nn/safetensors.h"

namespace fs = std::filesystem;

namespace {

const fs::path& scratch() {
  static const fs::path dir = [] {
    fs::path d = fs::temp_directory_path() / ("pony_mpi_test_" + std::to_string(::getpid()));
    fs::remove_all(d);
    fs::create_directories(d);
    return d;
  }();
  return dir;
}

std::string read_text(const fs::path& p) {
  std::ifstream f(p);
  std::stringstream ss;
  ss << f.rdbuf();
  return ss.str();
}

// Runs a shell command with its output in `log`; returns the exit status.
int run(const std::string& cmd, const fs::path& log) {
  const std::string full = "PONY_THREADS=1 " + cmd + " >" + log.string() + " 2>&1";
  const int rc = std::system(full.c_str());
  return WIFEXITED(rc) ? WEXITSTATUS(rc) : 128;
}

std::string mpirun(int ranks) {
  // As root Open MPI needs the allow flags; --oversubscribe lets 2 ranks share fewer cores;
  // single-copy shared memory (CMA) is often not permitted in containers.
  return std::string("OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1 "
                     "OMPI_MCA_btl_vader_single_copy_mechanism=none OMPI_MCA_rmaps_base_oversubscribe=1 ") +
         PONY_MPIRUN + " --oversubscribe -np " + std::to_string(ranks) + " ";
}

// The reason to skip, or "" when MPI runs can be tested.
std::string skip_reason() {
  if (!PONY_MPI_BUILT) return "the build has no MPI (PONY_MPI found no MPI C bindings)";
  if (std::string(PONY_MPIRUN).empty() || !fs::exists(PONY_MPIRUN)) return "mpirun was not found at configure time";
  return "";
}

const fs::path& dataset() {
  static const fs::path data = [] {
    const fs::path d = scratch() / "data";
    const int rc = run(std::string(PONY_BIN) + " synth --sequences 2 --test-sequences 1 --frames 5 --size 32 --seed 2 "
                                               "--quiet --out " + d.string(),
                       scratch() / "synth.txt");
    EXPECT_EQ(rc, 0) << read_text(scratch() / "synth.txt");
    return d;
  }();
  return data;
}

// `pony train --preset tiny` into scratch()/name with `extra` flags, on `ranks` ranks (0: no mpirun).
fs::path train(const std::string& name, int ranks, const std::string& extra) {
  const fs::path out = scratch() / name;
  const fs::path log = scratch() / (name + ".txt");
  const std::string preset = extra.find("--config") == std::string::npos ? " --preset tiny" : "";
  const std::string cmd = (ranks > 0 ? mpirun(ranks) : std::string()) + PONY_BIN + " train" + preset + " --data " +
                          dataset().string() + " --out " + out.string() + " " + extra;
  const int rc = run(cmd, log);
  EXPECT_EQ(rc, 0) << cmd << "\n" << read_text(log);
  return out;
}

fs::path last_checkpoint(const fs::path& run_dir) { return fs::canonical(run_dir / "checkpoints" / "last"); }

struct Comparison {
  std::vector<std::string> only_one;  // tensors in one checkpoint only
  std::vector<std::string> differ;    // tensors whose bytes differ
  double relative = 0;                // ||a - b|| / ||b|| over the parameters (not optim.*)
  std::string worst;                  // the parameter with the largest relative difference
  double worst_relative = 0;
  size_t tensors = 0;
};

Comparison compare_checkpoints(const fs::path& a, const fs::path& b) {
  const pony::SafeTensors A = pony::SafeTensors::load(a.string()), B = pony::SafeTensors::load(b.string());
  Comparison c;
  double diff2 = 0, norm2 = 0;
  for (const auto& e : A.entries()) {
    if (!B.contains(e.name)) {
      c.only_one.push_back(e.name);
      continue;
    }
    ++c.tensors;
    const auto ra = A.raw(e.name), rb = B.raw(e.name);
    if (ra.size() != rb.size() || !std::equal(ra.begin(), ra.end(), rb.begin())) c.differ.push_back(e.name);
    if (e.name.rfind("optim.", 0) == 0 || e.dtype != pony::DType::F32) continue;
    std::vector<pony::real> va(size_t(e.numel())), vb(size_t(e.numel()));
    A.read_into(e.name, va);
    B.read_into(e.name, vb);
    double d2 = 0, n2 = 0;
    for (size_t i = 0; i < va.size(); ++i) {
      d2 += (double(va[i]) - double(vb[i])) * (double(va[i]) - double(vb[i]));
      n2 += double(vb[i]) * double(vb[i]);
    }
    diff2 += d2, norm2 += n2;
    const double rel = n2 > 0 ? std::sqrt(d2 / n2) : std::sqrt(d2);
    if (rel > c.worst_relative) c.worst_relative = rel, c.worst = e.name;
  }
  for (const auto& e : B.entries())
    if (!A.contains(e.name)) c.only_one.push_back(e.name);
  c.relative = norm2 > 0 ? std::sqrt(diff2 / norm2) : 0;
  return c;
}

std::string summary(const Comparison& c) {
  char rel[96];
  std::snprintf(rel, sizeof rel, "relative %.3e, worst tensor %.3e (", c.relative, c.worst_relative);
  std::string s = std::to_string(c.tensors) + " common tensors, " + std::to_string(c.differ.size()) + " differ, " +
                  rel + c.worst + ")";
  for (size_t i = 0; i < std::min<size_t>(c.differ.size(), 5); ++i) s += "\n  differs: " + c.differ[i];
  for (const auto& n : c.only_one) s += "\n  in one only: " + n;
  return s;
}

class Mpi : public ::testing::Test {
 protected:
  void SetUp() override {
    const std::string why = skip_reason();
    if (!why.empty()) GTEST_SKIP() << why;
  }
};

// The issue's equality: 2 ranks x 1 clip = 1 process x 2 clips, bit for bit, with --deterministic.
TEST_F(Mpi, DeterministicTwoRanksEqualOneProcessBitForBit) {
  const std::string flags = "--deterministic --steps 10 --seed 1";
  const fs::path one = train("det_np1_b2", 0, flags + " --batch-per-rank 2");
  const fs::path two = train("det_np2_b1", 2, flags + " --batch-per-rank 1");
  ASSERT_FALSE(HasFailure());
  EXPECT_EQ(last_checkpoint(one).filename(), "step_00000010.safetensors");
  const Comparison c = compare_checkpoints(last_checkpoint(one), last_checkpoint(two));
  EXPECT_GT(c.tensors, 10u);
  EXPECT_TRUE(c.only_one.empty()) << summary(c);
  EXPECT_TRUE(c.differ.empty()) << summary(c);
  // And the run moved: a 10-step run differs from the seeded start (a 1-step run here).
  const fs::path short_run = train("det_np1_b2_1step", 0, "--deterministic --steps 1 --seed 1 --batch-per-rank 2");
  EXPECT_FALSE(compare_checkpoints(last_checkpoint(one), last_checkpoint(short_run)).differ.empty());
}

// Without --deterministic: one all-reduce of the gradient buffer; the same up to rounding.
TEST_F(Mpi, AllreduceTwoRanksWithin1e6OfOneProcess) {
  const std::string flags = "--steps 10 --seed 1";
  const fs::path one = train("nd_np1_b2", 0, flags + " --batch-per-rank 2");
  const fs::path two = train("nd_np2_b1", 2, flags + " --batch-per-rank 1");
  ASSERT_FALSE(HasFailure());
  const Comparison c = compare_checkpoints(last_checkpoint(one), last_checkpoint(two));
  EXPECT_TRUE(c.only_one.empty()) << summary(c);
  EXPECT_LE(c.relative, 1e-6) << summary(c);
  std::printf("non-deterministic np2 x 1 vs np1 x 2 after 10 steps: %s\n", summary(c).c_str());
}

// Rank 0 alone writes: one log line per step (two writers would append each twice), one
// checkpoint series, one report on stdout; and a run dir a second rank found is refused alike.
TEST_F(Mpi, RankZeroAloneWritesTheRunDirectory) {
  const fs::path out = train("writers", 2, "--steps 12 --seed 3 --batch-per-rank 1");
  ASSERT_FALSE(HasFailure());
  std::ifstream log(out / "log.jsonl");
  std::vector<int> iters;
  for (std::string line; std::getline(log, line);) {
    const auto at = line.find("\"iter\":");
    ASSERT_NE(at, std::string::npos) << line;
    iters.push_back(std::atoi(line.c_str() + at + 7));
  }
  std::vector<int> expected(12);
  for (int i = 0; i < 12; ++i) expected[size_t(i)] = i + 1;
  EXPECT_EQ(iters, expected);
  std::set<std::string> files;
  for (const auto& e : fs::directory_iterator(out / "checkpoints")) files.insert(e.path().filename().string());
  EXPECT_EQ(files, (std::set<std::string>{"last", "step_00000010.json", "step_00000010.safetensors",
                                          "step_00000012.json", "step_00000012.safetensors"}));
  EXPECT_TRUE(fs::exists(out / "plots" / "losses.png"));
  EXPECT_TRUE(fs::exists(out / "vis" / "pretrain_00000010.png"));
  // No temporary left behind by a second writer racing the first.
  for (const auto& e : fs::recursive_directory_iterator(out))
    EXPECT_EQ(e.path().filename().string().find(".tmp"), std::string::npos) << e.path();
  const std::string said = read_text(scratch() / "writers.txt");
  size_t reports = 0;
  for (size_t at = said.find("pony train: run in"); at != std::string::npos; at = said.find("pony train: run in", at + 1))
    ++reports;
  EXPECT_EQ(reports, 1u) << said;
  // Starting again into the same directory without --resume fails on every rank, status 2.
  const int rc = run(mpirun(2) + PONY_BIN + " train --preset tiny --data " + dataset().string() + " --out " +
                         out.string() + " --steps 1",
                     scratch() / "writers_again.txt");
  EXPECT_EQ(rc, 2) << read_text(scratch() / "writers_again.txt");
}

// parallel.json keeps the split: a 2-rank run resumed in one process (another global batch) is
// refused with status 2 and a message naming the file; on 2 ranks it continues.
TEST_F(Mpi, ResumeOnAnotherRankCountIsRefused) {
  const fs::path out = train("split", 2, "--steps 1 --batch-per-rank 1");
  ASSERT_FALSE(HasFailure());
  EXPECT_EQ(read_text(out / "parallel.json"), "{\"ranks\":2,\"deterministic\":false}\n");
  const fs::path log = scratch() / "split_one.txt";
  const int rc = run(std::string(PONY_BIN) + " train --preset tiny --batch-per-rank 1 --steps 1 --resume --data " +
                         dataset().string() + " --out " + out.string(),
                     log);
  EXPECT_EQ(rc, 2) << read_text(log);
  EXPECT_NE(read_text(log).find("parallel.json"), std::string::npos) << read_text(log);
  EXPECT_EQ(last_checkpoint(out).filename(), "step_00000001.safetensors");
  train("split", 2, "--steps 1 --batch-per-rank 1 --resume");
  EXPECT_EQ(last_checkpoint(out).filename(), "step_00000002.safetensors");
}

// Stopped at 4 (in a 6-step pretrain), resumed under mpirun across the pretrain -> stage1
// boundary to 10: the bits of an uninterrupted 2-rank run (deterministic mode).
TEST_F(Mpi, ResumeUnderMpirunEqualsUninterrupted) {
  const fs::path config = scratch() / "short_pretrain.json";
  {
    std::ofstream f(config);
    f << R"({"preset": "tiny", "train": {"pretrain": {"iterations": 6}}})";
  }
  const std::string flags = "--config " + config.string() + " --deterministic --seed 4 --batch-per-rank 1";
  const fs::path whole = train("resume_whole", 2, flags + " --steps 10");
  const fs::path parts = train("resume_parts", 2, flags + " --steps 4");
  ASSERT_FALSE(HasFailure());
  EXPECT_EQ(last_checkpoint(parts).filename(), "step_00000004.safetensors");
  train("resume_parts", 2, flags + " --steps 6 --resume");
  ASSERT_FALSE(HasFailure());
  EXPECT_EQ(last_checkpoint(parts).filename(), "step_00000010.safetensors");
  EXPECT_EQ(last_checkpoint(whole).filename(), "step_00000010.safetensors");
  // Both went through stage 1 (log lines 7-10 are stage1 steps).
  EXPECT_NE(read_text(parts / "log.jsonl").find("\"stage1\""), std::string::npos);
  const Comparison c = compare_checkpoints(last_checkpoint(whole), last_checkpoint(parts));
  EXPECT_TRUE(c.only_one.empty()) << summary(c);
  EXPECT_TRUE(c.differ.empty()) << summary(c);
}

}  // namespace

int main(int argc, char** argv) {
  ::testing::InitGoogleTest(&argc, argv);
  const int rc = RUN_ALL_TESTS();
  fs::remove_all(scratch());
  return rc;
}
