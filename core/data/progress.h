// progress.h: a progress report for long work (pony synth, prep, train): on a terminal one line
// redrawn in place with a bar, the rate and the ETA; otherwise (a log file, CI) a plain line at
// most every few seconds and one at the end, so logs stay short. Thread-safe: workers call tick().
#pragma once
#include <chrono>
#include <cstdint>
#include <cstdio>
#include <mutex>
#include <string>

namespace pony::data {

class Progress {
 public:
  enum class Mode { kAuto, kTerminal, kLog, kQuiet };
  // `unit` names what is counted ("frames"); kAuto picks kTerminal when `out` is a TTY.
  Progress(std::string label, int64_t total, std::string unit = "items", Mode mode = Mode::kAuto,
           std::FILE* out = stderr);
  ~Progress();  // finishes the line if finish() was not called
  Progress(const Progress&) = delete;
  Progress& operator=(const Progress&) = delete;

  void tick(int64_t n = 1);
  // Prints the final line (count, elapsed time, mean rate); later calls do nothing.
  void finish();

  int64_t done() const;
  double elapsed_seconds() const;
  Mode mode() const { return mode_; }

  // "1:02:03", "4:05" or "7s" (exposed for tests).
  static std::string format_duration(double seconds);

 private:
  void print_locked(bool final_line);

  std::string label_, unit_;
  int64_t total_ = 0, done_ = 0;
  Mode mode_;
  std::FILE* out_;
  std::chrono::steady_clock::time_point start_, last_print_;
  bool finished_ = false;
  mutable std::mutex mu_;
};

}  // namespace pony::data
