// disk_full_test.cpp: Checkpoints::save when the disk fills, in a forked child (so the limits and
// mounts stay there): under RLIMIT_FSIZE (SIGXFSZ ignored, write() fails with EFBIG) and on a tiny
// tmpfs (root only; a private mount namespace), both when the safetensors file does not fit and
// when it fits but its sidecar does not. Each time: the error names the checkpoint file, the
// previous checkpoints still verify, `last` still names the newest of them, the failed step leaves
// no file and no temporary. Also: temporaries left by a kill are removed by the next save.
#include <gtest/gtest.h>
#include <sched.h>
#include <sys/mount.h>
#include <sys/statvfs.h>

#include <csignal>
#include <functional>

#include "autodiff/error.h"
#include "core/data/dataset_format.h"
#include "core/train/checkpoints.h"
#include "nn/optim.h"
#include "nn/params.h"
#include "tests/faults/faults_common.h"

namespace pony::faults {
namespace {

using train::Checkpoints;

// About 3 x 40 KB of parameters, Adam moments included: far above the limits used here.
struct Model {
  ParamStore store;
  std::unique_ptr<Adam> adam;
  Model() {
    Rng rng(3);
    store.add("a.w", Shape{100, 100}, init::normal(rng, 1));
    store.add("b.w", Shape{7}, init::normal(rng, 1));
    store.finalize();
    adam = std::make_unique<Adam>(store);
  }
  void step() {
    for (Param& p : store)
      for (size_t i = 0; i < p.grads().size(); ++i) p.grads()[i] = p.values()[i];
    adam->step();
  }
};

std::string step_name(int it, const char* ext = ".safetensors") {
  char b[40];
  std::snprintf(b, sizeof b, "step_%08d%s", it, ext);
  return b;
}

// Runs `body` in a child; what it returns (a failure list, or "" when all is well) comes back.
std::string in_child(const fs::path& report, const std::function<std::string()>& body) {
  const pid_t pid = ::fork();
  if (pid == 0) {
    std::string r;
    try {
      r = body();
    } catch (const std::exception& e) {
      r = std::string("child threw: ") + e.what();
    }
    std::ofstream(report) << r;
    std::fflush(nullptr);
    ::_exit(0);
  }
  const int st = wait_child(pid);
  if (!WIFEXITED(st)) return "child died with signal " + std::to_string(WTERMSIG(st));
  return slurp(report);
}

// The checkpoints folder after a failed save of step `failed`: steps `kept` complete, `last` at
// the newest of them, nothing of the failed step, no temporary. Failures as text.
std::string state_after_failure(const fs::path& ck, const std::vector<int>& kept, int failed) {
  std::string bad;
  for (int k : kept) {
    try {
      Checkpoints::verify(ck / step_name(k));
    } catch (const Error& e) {
      bad += std::string("previous checkpoint broken: ") + e.what() + "\n";
    }
  }
  if (last_target(ck) != step_name(kept.back())) bad += "last names '" + last_target(ck) + "'\n";
  for (const char* ext : {".safetensors", ".json"})
    if (fs::exists(ck / step_name(failed, ext))) bad += "the failed step left " + step_name(failed, ext) + "\n";
  for (const auto& t : temp_files(ck)) bad += "temporary left: " + t + "\n";
  return bad;
}

// Saves step `it`, expecting a pony::Error that names the checkpoint file and `reason`.
std::string expect_failed_save(Checkpoints& c, Model& m, int it, const std::string& reason) {
  try {
    c.save(m.store, m.adam.get(), it, Rng(it), "pretrain", 0, "{}");
  } catch (const Error& e) {
    const std::string w = e.what();
    std::string bad;
    if (w.find((c.dir() / step_name(it)).string()) == std::string::npos) bad += "error does not name the file: " + w + "\n";
    if (w.find(reason) == std::string::npos) bad += "error does not say '" + reason + "': " + w + "\n";
    return bad;
  }
  return "save of step " + std::to_string(it) + " succeeded on a full disk\n";
}

TEST(DiskFull, FileSizeLimitDuringACheckpointKeepsThePreviousOnesAndNamesTheFile) {
  Scratch tmp("fsize");
  const fs::path ck = tmp.path / "ck";
  Model m;
  Checkpoints c(ck, 2);
  for (int it = 1; it <= 2; ++it) {
    m.step();
    c.save(m.store, m.adam.get(), it, Rng(it), "pretrain", 0, "{}");
  }
  m.step();
  const std::string bad = in_child(tmp.path / "report.txt", [&] {
    std::signal(SIGXFSZ, SIG_IGN);
    struct rlimit rl;
    rl.rlim_cur = rl.rlim_max = 16 << 10;
    if (::setrlimit(RLIMIT_FSIZE, &rl) != 0) return std::string("setrlimit failed");
    return expect_failed_save(c, m, 3, std::strerror(EFBIG));
  });
  EXPECT_EQ(bad, "");
  EXPECT_EQ(state_after_failure(ck, {1, 2}, 3), "");
  // With room again the same step saves and becomes the newest.
  c.save(m.store, m.adam.get(), 3, Rng(3), "pretrain", 0, "{}");
  EXPECT_EQ(last_target(ck), step_name(3));
  EXPECT_EQ(c.latest()->iter, 3);
}

// Every atomic text output (configs, sidecars, dataset.json, metrics): a write that fails for
// lack of space keeps the old file, leaves no temporary and names the file.
TEST(DiskFull, AnAtomicTextWriteThatFailsKeepsTheOldFileAndLeavesNoTemporary) {
  Scratch tmp("text");
  const fs::path file = tmp.path / "out.json";
  data::write_text_atomic(file, "old");
  const std::string bad = in_child(tmp.path / "report.txt", [&] {
    std::signal(SIGXFSZ, SIG_IGN);
    struct rlimit rl;
    rl.rlim_cur = rl.rlim_max = 4 << 10;
    if (::setrlimit(RLIMIT_FSIZE, &rl) != 0) return std::string("setrlimit failed");
    try {
      data::write_text_atomic(file, std::string(64 << 10, 'x'));
    } catch (const Error& e) {
      const std::string what = e.what();
      return what.find(file.string()) == std::string::npos ? "the error does not name the file: " + what : "";
    }
    return std::string("a 64 KiB write under a 4 KiB limit did not fail");
  });
  EXPECT_EQ(bad, "");
  EXPECT_EQ(slurp(file), "old");
  for (const auto& e : fs::directory_iterator(tmp.path))
    EXPECT_TRUE(e.path().filename() == "out.json" || e.path().filename() == "report.txt") << e.path();
}

TEST(DiskFull, TemporariesLeftByAKillAreRemovedByTheNextSave) {
  Scratch tmp("stale");
  const fs::path ck = tmp.path / "ck";
  Model m;
  Checkpoints c(ck, 2);
  c.save(m.store, m.adam.get(), 1, Rng(1), "pretrain", 0, "{}");
  // What a SIGKILL inside each write leaves (the names nn/safetensors and write_text_atomic use).
  for (const char* name : {"step_00000002.safetensors.tmp-4242-0", "step_00000002.tmp.json", "last.tmp-4242", "last.tmp"})
    std::ofstream(ck / name) << "partial";
  std::ofstream(ck / "notes.tmp.txt") << "not ours";
  ASSERT_EQ(temp_files(ck).size(), 5u);
  c.save(m.store, m.adam.get(), 2, Rng(2), "pretrain", 0, "{}");
  EXPECT_EQ(temp_files(ck), std::vector<std::string>{"notes.tmp.txt"});
  EXPECT_EQ(last_target(ck), step_name(2));
}

// A private mount namespace with a tmpfs of `bytes` at `where` for the child's lifetime, or why not.
std::string mount_tmpfs(const fs::path& where, size_t bytes) {
  if (::unshare(CLONE_NEWNS) != 0) return std::string("unshare(CLONE_NEWNS): ") + std::strerror(errno);
  if (::mount("none", "/", nullptr, MS_REC | MS_PRIVATE, nullptr) != 0)
    return std::string("make / private: ") + std::strerror(errno);
  const std::string opts = "size=" + std::to_string(bytes);
  if (::mount("tmpfs", where.c_str(), "tmpfs", 0, opts.c_str()) != 0)
    return std::string("mount -t tmpfs: ") + std::strerror(errno);
  return "";
}

// Fills the filesystem of `dir` so that exactly `leave` bytes (a page multiple) stay free.
std::string fill_leaving(const fs::path& dir, uint64_t leave) {
  struct statvfs sv;
  if (::statvfs(dir.c_str(), &sv) != 0) return "statvfs failed";
  const uint64_t free_bytes = uint64_t(sv.f_bavail) * sv.f_frsize;
  if (free_bytes < leave) return "less free space than expected";
  std::ofstream f(dir / "filler", std::ios::binary);
  const std::vector<char> page(4096, 'x');
  for (uint64_t n = 0; n < (free_bytes - leave) / 4096; ++n) f.write(page.data(), 4096);
  f.flush();
  return f.good() ? "" : "could not write the filler";
}

TEST(DiskFull, FullTmpfsDuringTheFileOrItsSidecarKeepsThePreviousCheckpoints) {
  if (::geteuid() != 0) GTEST_SKIP() << "needs root to mount a tmpfs";
  Scratch tmp("tmpfs");
  const fs::path mnt = tmp.path / "mnt";
  fs::create_directories(mnt);
  const std::string report = in_child(tmp.path / "report.txt", [&]() -> std::string {
    if (std::string why = mount_tmpfs(mnt, 1 << 20); !why.empty()) return "SKIP " + why;
    const fs::path ck = mnt / "ck";
    Model m;
    Checkpoints c(ck, 2);
    m.step();
    const uint64_t bytes = c.save(m.store, m.adam.get(), 1, Rng(1), "pretrain", 0, "{}").bytes;
    const uint64_t pages = (bytes + 4095) / 4096 * 4096;
    std::string bad;
    // 1: no room for the safetensors file.
    m.step();
    if (auto e = fill_leaving(mnt, 4096); !e.empty()) return e;
    bad += expect_failed_save(c, m, 2, std::strerror(ENOSPC));
    bad += state_after_failure(ck, {1}, 2);
    // 2: room for the safetensors file but not for its sidecar.
    fs::remove(mnt / "filler");
    if (auto e = fill_leaving(mnt, pages); !e.empty()) return e;
    bad += expect_failed_save(c, m, 2, "step_00000002.json failed (No space left on device)");
    bad += state_after_failure(ck, {1}, 2);
    // 3: room again.
    fs::remove(mnt / "filler");
    c.save(m.store, m.adam.get(), 2, Rng(2), "pretrain", 0, "{}");
    if (last_target(ck) != step_name(2)) bad += "after freeing space, last names " + last_target(ck) + "\n";
    return bad;
  });
  if (report.rfind("SKIP ", 0) == 0) GTEST_SKIP() << report.substr(5);
  EXPECT_EQ(report, "");
}

}  // namespace
}  // namespace pony::faults
