// checkpoints.h: the checkpoints/ folder of a run: numbered checkpoints with a checksummed
// sidecar, keep-K pruning, the `last` pointer, and finding the newest complete checkpoint.
//
// Files (iter zero-padded to 8 digits so that names sort in step order):
//   step_<iter>.safetensors  parameters + Adam state + RNG + config (nn/checkpoint.h; the Adam
//                            moments and per-parameter step counts live in its optim.* entries)
//   step_<iter>.json         {"iter", "phase", "phase_begin", "file", "bytes", "fnv1a64", "rng_state",
//                            "optimizer"}: written after the safetensors file is complete
//   last                     symlink to the newest complete step_<iter>.safetensors (a text file
//                            holding that name where symlinks are not available)
// Write order: remove temporaries a killed save left -> safetensors (temp + rename) -> read back
// and checksum -> sidecar (temp + rename; if this fails, e.g. on a full disk, the new file is
// removed again) -> prune to the K newest -> `last` (temp + rename). A checkpoint is complete
// when its sidecar parses and the file's size and FNV-1a 64 checksum match it, so a kill at any
// moment leaves the previous checkpoint usable and `last` never names an incomplete one.
#pragma once
#include <array>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "nn/optim.h"
#include "nn/params.h"

namespace pony::train {

struct CheckpointInfo {
  std::filesystem::path file;     // the .safetensors
  std::filesystem::path sidecar;  // the .json
  int64_t iter = 0;
  std::string phase;
  int64_t phase_begin = 0;
  uint64_t bytes = 0;
  uint64_t checksum = 0;
  std::array<uint64_t, 4> rng_state{};
};

// FNV-1a 64 of a whole file; throws naming the file when it cannot be read.
uint64_t file_checksum(const std::filesystem::path& path);

class Checkpoints {
 public:
  using Warn = std::function<void(const std::string&)>;
  // `dir` is created if missing. keep <= 0 keeps every checkpoint.
  Checkpoints(std::filesystem::path dir, int keep, Warn warn = {});

  // Writes step_<iter> (see the write order above) and returns its info. Errors (I/O, a full
  // disk) throw pony::Error naming the file; the previous checkpoints and `last` stay intact and
  // the failed step leaves no file. Temporaries left by a killed earlier save are removed first.
  CheckpointInfo save(const ParamStore& store, const Adam* optim, int64_t iter, const Rng& rng,
                      const std::string& phase, int64_t phase_begin, const std::string& config_json);

  // Every complete checkpoint, newest first. Incomplete or corrupt ones are skipped with a warning
  // naming the file and the reason.
  std::vector<CheckpointInfo> list() const;
  std::optional<CheckpointInfo> latest() const;

  // Checks one checkpoint against its sidecar; throws pony::Error naming the file and what is wrong.
  static CheckpointInfo verify(const std::filesystem::path& safetensors_file);
  // The sidecar for a safetensors file just written (temp + rename).
  static CheckpointInfo vouch_for(const std::filesystem::path& file, const std::filesystem::path& sidecar,
                                  const Adam* optim, int64_t iter, const Rng& rng, const std::string& phase,
                                  int64_t phase_begin);

  const std::filesystem::path& dir() const { return dir_; }
  std::filesystem::path last_pointer() const { return dir_ / "last"; }

 private:
  void remove_temporaries() const;
  void prune() const;
  void point_last(const std::filesystem::path& file) const;
  std::filesystem::path dir_;
  int keep_;
  Warn warn_;
};

// A model directory (`pony export`): DIR/model.safetensors holds the parameters, the iteration
// and the config, without optimizer state (a third of a training checkpoint's size), and
// DIR/model.json its sidecar (size, checksum). Written atomically; the directory is created.
// Returns the safetensors path.
std::filesystem::path export_model(const std::filesystem::path& dir, const ParamStore& store, int64_t iter,
                                   const std::string& config_json);

// A --model argument: a run directory, its checkpoints/ folder, `last`, a model directory
// (export_model), a step_*.json sidecar or a .safetensors file -> the checkpoint file, verified
// against its sidecar when it has one.
// Throws pony::Error naming the path when it is none of these or the checkpoint is incomplete.
std::filesystem::path resolve_checkpoint(const std::filesystem::path& path);

}  // namespace pony::train
