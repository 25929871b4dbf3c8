// faults_common.h: what the fault tests share: a scratch directory, running `pony` as a child
// process (optionally under an RLIMIT_FSIZE with SIGXFSZ ignored, so a write past the limit fails
// with EFBIG instead of killing it), comparing two checkpoints tensor by tensor, and reading the
// state of a checkpoints/ folder (temporary files, incomplete steps, where `last` points).
#pragma once
#include <fcntl.h>
#include <signal.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstring>
#include <filesystem>
#include <fstream>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

#include "nn/safetensors.h"

namespace pony::faults {

namespace fs = std::filesystem;

struct Scratch {
  fs::path path;
  explicit Scratch(const std::string& tag)
      : path(fs::temp_directory_path() / ("pony_faults_" + tag + "_" + std::to_string(::getpid()))) {
    fs::remove_all(path);
    fs::create_directories(path);
  }
  ~Scratch() {
    std::error_code ec;
    fs::remove_all(path, ec);
  }
  Scratch(const Scratch&) = delete;
  Scratch& operator=(const Scratch&) = delete;
};

inline std::string slurp(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

struct ChildOptions {
  fs::path out, err;           // stdout / stderr of the child (empty: /dev/null)
  long long fsize_limit = -1;  // >= 0: RLIMIT_FSIZE in bytes, SIGXFSZ ignored
  bool ignore_sigxfsz = false;  // also without a limit (one set later with prlimit)
};

// fork + execv of `exe args...`; returns the pid (the caller waits or kills it).
inline pid_t spawn(const std::string& exe, const std::vector<std::string>& args, const ChildOptions& o = {}) {
  std::vector<std::string> all{exe};
  all.insert(all.end(), args.begin(), args.end());
  std::vector<char*> argv;
  for (auto& a : all) argv.push_back(a.data());
  argv.push_back(nullptr);
  const pid_t pid = ::fork();
  if (pid != 0) return pid;
  // Child: only async-signal-safe calls from here to exec.
  auto redirect = [](const fs::path& p, int fd) {
    const int f = ::open(p.empty() ? "/dev/null" : p.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    if (f >= 0) ::dup2(f, fd), ::close(f);
  };
  redirect(o.out, 1);
  redirect(o.err, 2);
  if (o.fsize_limit >= 0 || o.ignore_sigxfsz) ::signal(SIGXFSZ, SIG_IGN);  // an ignored disposition survives exec
  if (o.fsize_limit >= 0) {
    struct rlimit rl;
    rl.rlim_cur = rl.rlim_max = rlim_t(o.fsize_limit);
    ::setrlimit(RLIMIT_FSIZE, &rl);
  }
  ::execv(argv[0], argv.data());
  ::_exit(127);
}

// The wait status of a finished child.
inline int wait_child(pid_t pid) {
  int status = 0;
  while (::waitpid(pid, &status, 0) < 0 && errno == EINTR) {
  }
  return status;
}

// Exit code of a run to completion, or 128 + signal.
inline int run(const std::string& exe, const std::vector<std::string>& args, const ChildOptions& o = {}) {
  const int st = wait_child(spawn(exe, args, o));
  return WIFEXITED(st) ? WEXITSTATUS(st) : 128 + WTERMSIG(st);
}

// Empty when both files hold the same tensors (names, dtypes, shapes, bytes) and the same
// "iteration" and "rng_state" metadata; else what differs first.
inline std::string checkpoint_difference(const fs::path& a, const fs::path& b) {
  const SafeTensors x = SafeTensors::load(a.string()), y = SafeTensors::load(b.string());
  if (x.entries().size() != y.entries().size())
    return std::to_string(x.entries().size()) + " vs " + std::to_string(y.entries().size()) + " tensors";
  for (const SafeTensorEntry& e : x.entries()) {
    const SafeTensorEntry* f = y.find(e.name);
    if (!f) return "tensor " + e.name + " missing from " + b.string();
    if (f->dtype != e.dtype || f->shape != e.shape) return "tensor " + e.name + ": dtype or shape differ";
    const auto p = x.raw(e.name), q = y.raw(e.name);
    if (p.size() != q.size() || std::memcmp(p.data(), q.data(), p.size()) != 0) return "tensor " + e.name + ": values differ";
  }
  for (const char* k : {"iteration", "rng_state"})
    if (x.metadata(k) != y.metadata(k)) return std::string("metadata ") + k + ": " + x.metadata(k) + " vs " + y.metadata(k);
  return "";
}

// Files in a checkpoints/ folder that a complete write never leaves: temporaries.
inline std::vector<std::string> temp_files(const fs::path& dir) {
  std::vector<std::string> out;
  std::error_code ec;
  for (const auto& e : fs::directory_iterator(dir, ec))
    if (e.path().filename().string().find(".tmp") != std::string::npos) out.push_back(e.path().filename().string());
  return out;
}

// The file `last` names (symlink or text pointer), or empty.
inline std::string last_target(const fs::path& dir) {
  const fs::path last = dir / "last";
  std::error_code ec;
  if (fs::is_symlink(last, ec)) return fs::read_symlink(last, ec).filename().string();
  if (!fs::exists(last, ec)) return "";
  std::string s = slurp(last);
  while (!s.empty() && (s.back() == '\n' || s.back() == '\r')) s.pop_back();
  return s;
}

}  // namespace pony::faults
