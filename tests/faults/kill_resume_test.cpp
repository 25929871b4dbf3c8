// kill_resume_test.cpp: `pony train` as a child process (PONY_EXE) on a tiny dataset made once by
// `pony synth`, with a checkpoint after every step (keep 2). Against one uninterrupted run:
//   - 10 trials SIGKILL a run at a seeded random moment (some wait for a checkpoint temporary to
//     appear or for the rename of a new step file, so the kill lands inside a checkpoint write),
//     then `--resume` to the end: the final tensors and the logged losses equal the reference's
//     bit for bit, and no temporary file is left;
//   - a truncated or corrupt newest checkpoint: `--resume` warns naming it, resumes from the one
//     before and ends bit-identical;
//   - a full disk (RLIMIT_FSIZE set with prlimit on the running child, SIGXFSZ ignored, so the
//     next checkpoint write fails with EFBIG): exit status 2, the error names the file, the
//     previous checkpoints still verify, `last` still names the newest complete one, no temporary
//     is left, and a later `--resume` ends bit-identical.
// A trial killed before config.json exists is started afresh (there is no run to resume yet).
#include <gtest/gtest.h>
#include <poll.h>
#include <sys/inotify.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <functional>
#include <random>
#include <regex>
#include <thread>

#include <nlohmann/json.hpp>

#include "autodiff/error.h"
#include "core/train/checkpoints.h"
#include "tests/faults/faults_common.h"

namespace pony::faults {
namespace {

using Clock = std::chrono::steady_clock;
constexpr int kSteps = 22;  // 12 pretrain + 6 stage 1 + 4 stage 2
const char* kFinal = "step_00000022.safetensors";

std::string step_name(int it) {
  char b[40];
  std::snprintf(b, sizeof b, "step_%08d.safetensors", it);
  return b;
}

// The log without its timings: what the steps computed.
std::vector<nlohmann::json> log_without_timing(const fs::path& log) {
  std::vector<nlohmann::json> out;
  std::istringstream in(slurp(log));
  std::string line;
  while (std::getline(in, line)) {
    nlohmann::json j = nlohmann::json::parse(line, nullptr, false);
    if (j.is_discarded()) {
      out.push_back("<torn line>");
      continue;
    }
    j.erase("sec_per_iter");
    out.push_back(j);
  }
  return out;
}

class KillResume : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    scratch_ = new Scratch("kill");
    const fs::path root = scratch_->path;
    ASSERT_EQ(run(PONY_EXE, {"synth", "--sequences", "2", "--test-sequences", "0", "--frames", "5", "--size", "32",
                             "--seed", "2", "--out", (root / "data").string(), "--quiet"}),
              0);
    std::ofstream(root / "config.json")
        << R"({"preset": "tiny", "train": {"checkpoint_every": 1, "keep_checkpoints": 2, "vis_every": 8,
               "pretrain": {"iterations": 12}, "stage1": {"iterations": 6}, "stage2": {"iterations": 4}}})";
    const auto t0 = Clock::now();
    ASSERT_EQ(train(root / "ref", false, root / "ref_err.txt"), 0) << slurp(root / "ref_err.txt");
    ref_seconds_ = std::chrono::duration<double>(Clock::now() - t0).count();
    ASSERT_EQ(last_target(root / "ref" / "checkpoints"), kFinal);
  }
  static void TearDownTestSuite() {
    delete scratch_;
    scratch_ = nullptr;
  }

  static std::vector<std::string> train_args(const fs::path& out, bool resume, int steps = -1) {
    std::vector<std::string> a{"train", "--config", (scratch_->path / "config.json").string(), "--data",
                               (scratch_->path / "data").string(), "--out", out.string()};
    if (resume) a.push_back("--resume");
    if (steps > 0) a.insert(a.end(), {"--steps", std::to_string(steps)});
    return a;
  }
  static int train(const fs::path& out, bool resume, const fs::path& err, long long fsize_limit = -1, int steps = -1) {
    ChildOptions o;
    o.err = err;
    o.fsize_limit = fsize_limit;
    return run(PONY_EXE, train_args(out, resume, steps), o);
  }
  static fs::path ref() { return scratch_->path / "ref"; }

  // The final checkpoint and the log of `run_dir` against the reference's.
  static void expect_same_as_reference(const fs::path& run_dir, const std::string& what) {
    const fs::path ck = run_dir / "checkpoints";
    ASSERT_EQ(last_target(ck), kFinal) << what;
    EXPECT_EQ(checkpoint_difference(ref() / "checkpoints" / kFinal, ck / kFinal), "") << what;
    EXPECT_EQ(log_without_timing(run_dir / "log.jsonl"), log_without_timing(ref() / "log.jsonl")) << what;
    EXPECT_EQ(temp_files(ck), std::vector<std::string>{}) << what;
    EXPECT_NO_THROW(train::Checkpoints::verify(ck / kFinal)) << what;
  }

  static Scratch* scratch_;
  static double ref_seconds_;
};
Scratch* KillResume::scratch_ = nullptr;
double KillResume::ref_seconds_ = 0;

// What a kill interrupted, read from the folder it left: empty when no checkpoint write was under
// way (every step file vouched for, `last` at the newest, no temporaries, no unpruned extra).
std::string checkpoint_write_state(const fs::path& ck, int keep) {
  if (!fs::is_directory(ck)) return "";
  if (!temp_files(ck).empty()) return "temporary " + temp_files(ck)[0];
  std::vector<std::string> complete;
  for (const auto& e : fs::directory_iterator(ck)) {
    const fs::path p = e.path();
    if (p.extension() != ".safetensors") continue;
    fs::path side = p;
    side.replace_extension(".json");
    if (!fs::exists(side)) return p.filename().string() + " without its sidecar";
    complete.push_back(p.filename().string());
  }
  std::sort(complete.begin(), complete.end());
  if (!complete.empty() && last_target(ck) != complete.back()) return "last not yet moved to " + complete.back();
  if (int(complete.size()) > keep) return "not yet pruned";
  return "";
}

bool child_exited(pid_t child) {
  siginfo_t si{};
  return ::waitid(P_PID, id_t(child), &si, WEXITED | WNOHANG | WNOWAIT) == 0 && si.si_pid == child;
}

// Waits (up to `timeout`) for an inotify event in `dir` whose name contains `part`, or for the
// child to exit; true on the event.
bool wait_for_event(const fs::path& dir, uint32_t mask, const std::string& part, pid_t child, double timeout) {
  const auto until = Clock::now() + std::chrono::duration<double>(timeout);
  while (!fs::is_directory(dir)) {
    if (Clock::now() > until || child_exited(child)) return false;
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }
  const int fd = inotify_init1(IN_CLOEXEC | IN_NONBLOCK);
  if (fd < 0) return false;
  inotify_add_watch(fd, dir.c_str(), mask);
  alignas(inotify_event) char buf[8192];
  bool hit = false;
  while (!hit && Clock::now() < until) {
    pollfd p{fd, POLLIN, 0};
    if (::poll(&p, 1, 5) > 0) {
      const ssize_t n = ::read(fd, buf, sizeof buf);
      for (ssize_t off = 0; n > 0 && off < n;) {
        const auto* ev = reinterpret_cast<const inotify_event*>(buf + off);
        if (ev->len && std::string(ev->name).find(part) != std::string::npos) hit = true;
        off += ssize_t(sizeof(inotify_event) + ev->len);
      }
    }
    if (!hit && child_exited(child)) break;
  }
  ::close(fd);
  return hit;
}

TEST_F(KillResume, TenKillNineTrialsResumeToTheUninterruptedParametersBitForBit) {
  std::mt19937_64 gen(20261214);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  int in_write = 0, finished_before_kill = 0, fresh_restarts = 0;
  std::string summary;
  for (int trial = 0; trial < 10; ++trial) {
    const fs::path dir = scratch_->path / ("trial" + std::to_string(trial));
    const fs::path ck = dir / "checkpoints";
    // Spread over the run: trial k is killed in the k-th tenth of the first 85% of the
    // reference's duration (the event-triggered kinds then wait a little longer).
    const double at = 0.85 * ref_seconds_ * (trial + u(gen)) / 10.0;
    const int kind = trial % 5;  // 0-2: at that moment; 3: then at the next temporary; 4: at the next step rename
    const pid_t pid = spawn(PONY_EXE, train_args(dir, false), {});
    std::this_thread::sleep_for(std::chrono::duration<double>(at));
    if (kind == 3) wait_for_event(ck, IN_CREATE, ".safetensors.tmp", pid, 10);
    if (kind == 4) wait_for_event(ck, IN_MOVED_TO, ".safetensors", pid, 10);
    ::kill(pid, SIGKILL);
    const int st = wait_child(pid);
    const bool killed = WIFSIGNALED(st) && WTERMSIG(st) == SIGKILL;
    if (!killed) ++finished_before_kill;
    const std::string state = killed ? checkpoint_write_state(ck, 2) : "";
    if (!state.empty()) ++in_write;
    summary += "trial " + std::to_string(trial) + ": kind " + std::to_string(kind) + ", " +
               (killed ? "killed" : "finished first") + " after " + std::to_string(at).substr(0, 5) + " s" +
               (state.empty() ? "" : " inside a checkpoint write (" + state + ")") + "\n";

    // A kill before config.json was written leaves no run to resume: start it again.
    const bool has_run = fs::exists(dir / "config.json");
    if (!has_run) ++fresh_restarts;
    const fs::path err = dir.string() + "_resume.txt";
    ASSERT_EQ(train(dir, has_run, err), 0) << "trial " << trial << " resume failed:\n" << slurp(err) << summary;
    expect_same_as_reference(dir, "trial " + std::to_string(trial) + "\n" + summary);
  }
  std::printf("%s%d of 10 kills landed inside a checkpoint write; %d runs finished before the kill; %d had to start "
              "afresh; reference run %.2f s\n",
              summary.c_str(), in_write, finished_before_kill, fresh_restarts, ref_seconds_);
  RecordProperty("kills_inside_checkpoint_write", in_write);
  // The event-triggered trials exist to make this likely; one of four landing is the minimum.
  EXPECT_GE(in_write, 1) << summary;
  EXPECT_LE(finished_before_kill, 2) << "most trials must really be killed:\n" << summary;
}

// `--resume` after damaging the newest checkpoint: a warning names it and the step is redone.
void damage_and_resume(const fs::path& ref_dir, const fs::path& dir, bool truncate, const fs::path& err,
                       const std::function<int(const fs::path&, const fs::path&)>& resume) {
  fs::copy(ref_dir, dir, fs::copy_options::recursive | fs::copy_options::copy_symlinks);
  const fs::path newest = dir / "checkpoints" / kFinal;
  if (truncate) {
    fs::resize_file(newest, fs::file_size(newest) / 2);
  } else {
    std::fstream f(newest, std::ios::in | std::ios::out | std::ios::binary);
    f.seekp(std::streamoff(fs::file_size(newest) / 2));
    f.put('\x5a');
    f.put('\xa5');
  }
  ASSERT_EQ(resume(dir, err), 0) << slurp(err);
  const std::string msg = slurp(err);
  EXPECT_NE(msg.find(std::string(kFinal) + (truncate ? ": truncated" : ": corrupt")), std::string::npos) << msg;
  EXPECT_NE(msg.find("from " + step_name(kSteps - 1)), std::string::npos) << msg;
}

TEST_F(KillResume, ATruncatedNewestCheckpointIsNamedAndTheOneBeforeIsResumed) {
  const fs::path dir = scratch_->path / "truncated";
  damage_and_resume(ref(), dir, true, scratch_->path / "truncated.txt",
                    [](const fs::path& d, const fs::path& e) { return train(d, true, e); });
  expect_same_as_reference(dir, "after a truncated newest checkpoint");
}

TEST_F(KillResume, ACorruptNewestCheckpointIsNamedAndTheOneBeforeIsResumed) {
  const fs::path dir = scratch_->path / "corrupt";
  damage_and_resume(ref(), dir, false, scratch_->path / "corrupt.txt",
                    [](const fs::path& d, const fs::path& e) { return train(d, true, e); });
  expect_same_as_reference(dir, "after a corrupt newest checkpoint");
}

TEST_F(KillResume, AFullDiskDuringACheckpointNamesTheFileAndKeepsThePreviousOnes) {
  const fs::path dir = scratch_->path / "full";
  const fs::path ck = dir / "checkpoints";
  ASSERT_EQ(train(dir, false, scratch_->path / "full1.txt", -1, 3), 0) << slurp(scratch_->path / "full1.txt");
  ASSERT_EQ(last_target(ck), step_name(3));
  // The disk "fills" once the resumed run has written step 4: from then on no file may grow past
  // 3/4 of a checkpoint (the limit is set from outside with prlimit, because PoCL writes a
  // preprocessed kernel source of about a megabyte while it starts).
  const long long limit = (long long)fs::file_size(ck / step_name(3)) * 3 / 4;
  const fs::path err = scratch_->path / "full2.txt";
  ChildOptions o;
  o.err = err;
  o.ignore_sigxfsz = true;
  const pid_t pid = spawn(PONY_EXE, train_args(dir, true, 4), o);
  const bool saw_step4 = wait_for_event(ck, IN_MOVED_TO, "step_00000004.json", pid, 120);
  struct rlimit rl;
  rl.rlim_cur = rl.rlim_max = rlim_t(limit);
  const bool limited = ::prlimit(pid, RLIMIT_FSIZE, &rl, nullptr) == 0;
  const int st = wait_child(pid);
  const std::string msg = slurp(err);
  ASSERT_TRUE(saw_step4 && limited) << "step 4 was not written before the limit: " << msg;
  ASSERT_TRUE(WIFEXITED(st)) << "killed by signal " << WTERMSIG(st) << ": " << msg;
  EXPECT_EQ(WEXITSTATUS(st), 2) << msg;
  // The step that hit the limit is the one the error names.
  const std::smatch m = [&] {
    std::smatch r;
    static const std::regex re("error: .*step_([0-9]{8})\\.safetensors");
    std::regex_search(msg, r, re);
    return r;
  }();
  ASSERT_FALSE(m.empty()) << "the error does not name the checkpoint file: " << msg;
  const int failed = std::stoi(m[1].str());
  EXPECT_GE(failed, 5) << msg;
  EXPECT_NE(msg.find(std::strerror(EFBIG)), std::string::npos) << msg;
  EXPECT_EQ(last_target(ck), step_name(failed - 1));
  EXPECT_NO_THROW(train::Checkpoints::verify(ck / step_name(failed - 1)));
  EXPECT_NO_THROW(train::Checkpoints::verify(ck / step_name(failed - 2)));
  EXPECT_FALSE(fs::exists(ck / step_name(failed)));
  EXPECT_EQ(temp_files(ck), std::vector<std::string>{});
  // With room again the run continues from the last complete step and ends where the
  // uninterrupted one did.
  const fs::path err3 = scratch_->path / "full3.txt";
  ASSERT_EQ(train(dir, true, err3), 0) << slurp(err3);
  EXPECT_NE(slurp(err3).find("from " + step_name(failed - 1)), std::string::npos) << slurp(err3);
  expect_same_as_reference(dir, "after a full disk");
}

}  // namespace
}  // namespace pony::faults
