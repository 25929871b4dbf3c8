// run_dir.h: a training run's directory (DESIGN.md): config.json, log.jsonl, checkpoints/, plots/,
// vis/, and the rule for resuming a run with a (possibly edited) configuration.
//
// log.jsonl holds one JSON object per logged step:
//   {"iter": 120, "phase": "pretrain", "losses": {"total": 1.5, "mask": 0.02, ...}, "lr": 0.0001,
//    "sec_per_iter": 0.31}
// with "lr_groups": {"articulation": 0.001, ...} when prefixes have rates of their own, and, for a
// step whose loss or gradient was not finite, "skipped": "<term>". Lines are appended
// and flushed one at a time; a line torn by a kill is ignored by read_log and dropped on resume.
//
// Resume rule: the new configuration must equal the run's config.json except for fields that do
// not change what a step computes: train.log_every, vis_every, checkpoint_every,
// keep_checkpoints, threads and each phase's iterations (so a run can be extended). Anything else
// (model sizes, weights, schedule, seed, batch, lr, ...) is an error listing every differing field.
#pragma once
#include <cstdint>
#include <filesystem>
#include <string>
#include <utility>
#include <vector>

namespace pony::train {

struct LogRecord {
  int64_t iter = 0;
  std::string phase;
  std::vector<std::pair<std::string, double>> losses;  // "total" first, then the terms in the model's order
  double lr = 0;
  std::vector<std::pair<std::string, double>> lr_groups;  // prefix, rate (train.<phase>.lr_groups)
  double sec_per_iter = 0;
  std::string skipped;  // non-empty: the step was skipped because this term (or "gradient") was not finite
};

std::string log_record_to_json(const LogRecord& r);  // one line, no newline
// Reads every parsable line of a log.jsonl (a missing file is an empty log).
std::vector<LogRecord> read_log(const std::filesystem::path& path);

// The fields of the resume rule that differ between two config JSON texts, as "path: old -> new"
// lines (empty when they are compatible). Throws pony::Error when either text is not JSON.
std::vector<std::string> config_differences(const std::string& old_json, const std::string& new_json);

class RunDir {
 public:
  // A new run: creates the directory tree and writes config.json. Throws pony::Error when `root`
  // already holds a run (a config.json): resume it or choose another directory.
  static RunDir create(const std::filesystem::path& root, const std::string& config_json);
  // An existing run: checks config_json against its config.json by the resume rule (an error
  // lists the differing fields), rewrites config.json with the new text, and creates missing
  // subdirectories. Throws when `root` holds no config.json.
  static RunDir resume(const std::filesystem::path& root, const std::string& config_json);
  // resume() when root/config.json exists, else create().
  static RunDir open(const std::filesystem::path& root, const std::string& config_json);

  const std::filesystem::path& root() const { return root_; }
  std::filesystem::path config_path() const { return root_ / "config.json"; }
  std::filesystem::path log_path() const { return root_ / "log.jsonl"; }
  std::filesystem::path checkpoints() const { return root_ / "checkpoints"; }
  std::filesystem::path plots() const { return root_ / "plots"; }
  std::filesystem::path vis() const { return root_ / "vis"; }
  const std::string& config_json() const { return config_json_; }

  // Appends one line to log.jsonl and flushes it. Throws naming the file on I/O errors.
  void append_log(const LogRecord& r) const;
  std::vector<LogRecord> read_log() const { return train::read_log(log_path()); }
  // Keeps only the records with iter <= `iter` (rewritten atomically): on resume from a
  // checkpoint at `iter`, the steps after it will run again.
  void truncate_log(int64_t iter) const;

 private:
  RunDir(std::filesystem::path root, std::string config_json);
  void make_dirs() const;
  std::filesystem::path root_;
  std::string config_json_;
};

}  // namespace pony::train
