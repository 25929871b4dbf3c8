// progress.cpp: the progress report of progress.h.
#include "core/data/progress.h"

#include <unistd.h>

#include <algorithm>
#include <cmath>

namespace pony::data {

namespace {
constexpr double kTerminalInterval = 0.1;  // seconds between redraws on a terminal
constexpr double kLogInterval = 5.0;       // seconds between plain log lines
constexpr int kBarWidth = 28;
}  // namespace

Progress::Progress(std::string label, int64_t total, std::string unit, Mode mode, std::FILE* out)
    : label_(std::move(label)), unit_(std::move(unit)), total_(total < 0 ? 0 : total), mode_(mode), out_(out) {
  if (mode_ == Mode::kAuto) mode_ = (out_ && isatty(fileno(out_))) ? Mode::kTerminal : Mode::kLog;
  if (!out_) mode_ = Mode::kQuiet;
  start_ = last_print_ = std::chrono::steady_clock::now();
}

Progress::~Progress() { finish(); }

std::string Progress::format_duration(double s) {
  if (!std::isfinite(s) || s < 0) return "?";
  const int64_t t = int64_t(std::llround(s));
  char buf[64];
  if (t >= 3600)
    std::snprintf(buf, sizeof buf, "%lld:%02lld:%02lld", (long long)(t / 3600), (long long)(t / 60 % 60),
                  (long long)(t % 60));
  else if (t >= 60)
    std::snprintf(buf, sizeof buf, "%lld:%02lld", (long long)(t / 60), (long long)(t % 60));
  else
    std::snprintf(buf, sizeof buf, "%llds", (long long)t);
  return buf;
}

int64_t Progress::done() const {
  std::lock_guard<std::mutex> lock(mu_);
  return done_;
}

double Progress::elapsed_seconds() const {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
}

void Progress::tick(int64_t n) {
  std::lock_guard<std::mutex> lock(mu_);
  if (finished_) return;
  done_ += n;
  if (mode_ == Mode::kQuiet) return;
  const auto now = std::chrono::steady_clock::now();
  const double since = std::chrono::duration<double>(now - last_print_).count();
  const double interval = mode_ == Mode::kTerminal ? kTerminalInterval : kLogInterval;
  if (since >= interval || (mode_ == Mode::kTerminal && done_ >= total_)) {
    last_print_ = now;
    print_locked(false);
  }
}

void Progress::finish() {
  std::lock_guard<std::mutex> lock(mu_);
  if (finished_) return;
  finished_ = true;
  if (mode_ != Mode::kQuiet) print_locked(true);
}

void Progress::print_locked(bool final_line) {
  const double el = elapsed_seconds();
  const double rate = el > 0 ? double(done_) / el : 0;
  const double frac = total_ > 0 ? std::min(1.0, double(done_) / double(total_)) : 1.0;
  const double eta = rate > 0 ? double(total_ - done_) / rate : NAN;
  if (mode_ == Mode::kTerminal) {
    std::string bar(kBarWidth, ' ');
    const int filled = int(frac * kBarWidth);
    for (int i = 0; i < filled; ++i) bar[size_t(i)] = '#';
    std::fprintf(out_, "\r%s [%s] %lld/%lld %s  %.1f %s/s  %s %s\033[K", label_.c_str(), bar.c_str(),
                 (long long)done_, (long long)total_, unit_.c_str(), rate, unit_.c_str(),
                 final_line ? "took" : "ETA", format_duration(final_line ? el : eta).c_str());
    if (final_line) std::fputc('\n', out_);
  } else if (final_line) {
    std::fprintf(out_, "%s: done, %lld %s in %s (%.1f %s/s)\n", label_.c_str(), (long long)done_, unit_.c_str(),
                 format_duration(el).c_str(), rate, unit_.c_str());
  } else {
    std::fprintf(out_, "%s: %lld/%lld %s (%.0f%%), %.1f %s/s, ETA %s\n", label_.c_str(), (long long)done_,
                 (long long)total_, unit_.c_str(), 100 * frac, rate, unit_.c_str(), format_duration(eta).c_str());
  }
  std::fflush(out_);
}

}  // namespace pony::data
