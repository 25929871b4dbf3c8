// peer.cpp: the peer-script runner of bench.h: runs the script through popen and reads its JSON lines.
#include <sys/wait.h>

#include <cstdio>
#include <filesystem>
#include <nlohmann/json.hpp>

#include "autodiff/error.h"
#include "bench/bench.h"

namespace pony::bench {

std::string default_peer_script() {
  // The script lives in <source>/bench/peers/. PONY_SOURCE_DIR is set by the build: __FILE__ may
  // be relative (ccache's base_dir rewrites it), which would break runs from another directory.
  namespace fs = std::filesystem;
  const fs::path p = fs::path(PONY_SOURCE_DIR) / "bench" / "peers" / "torch_bench.py";
  std::error_code ec;
  return fs::exists(p, ec) ? p.string() : std::string();
}

namespace {

std::string shell_quote(const std::string& s) {
  std::string q = "'";
  for (char c : s) {
    if (c == '\'') q += "'\\''";
    else q += c;
  }
  return q + "'";
}

}  // namespace

PeerFigures run_peer_script(const std::string& python, const std::string& script, const std::vector<std::string>& names,
                            int threads, const TimingOptions& timing, std::string* log) {
  namespace fs = std::filesystem;
  std::error_code ec;
  PONY_CHECK(!script.empty() && fs::exists(script, ec), "peer script not found: '", script,
             "' (pass --peer-script PATH)");
  PONY_CHECK(python.find('/') == std::string::npos || fs::exists(python, ec), "--peer-python: no such file '",
             python, "'");
  std::string only;
  for (const auto& n : names) only += (only.empty() ? "" : ",") + n;
  char opts[160];
  std::snprintf(opts, sizeof opts, " --threads %d --min-time %g --min-reps %d --repeat %d", threads,
                timing.min_seconds, timing.min_reps, timing.repeat);
  const std::string cmd = shell_quote(python) + " " + shell_quote(script) + " --only " + shell_quote(only) + opts;
  std::fflush(stdout);
  FILE* f = popen(cmd.c_str(), "r");
  PONY_CHECK(f != nullptr, "cannot run the peer: ", cmd);
  PeerFigures out;
  std::string line;
  char buf[4096];
  auto take = [&](const std::string& l) {
    if (l.empty() || l[0] != '{') {
      if (log && !l.empty()) *log += "peer: " + l + "\n";
      return;
    }
    nlohmann::json j = nlohmann::json::parse(l, nullptr, false);
    if (j.is_discarded() || !j.is_object() || !j.contains("name")) return;
    const std::string name = j.value("name", "");
    if (j.contains("error")) {
      if (log) *log += "peer " + name + ": " + j.value("error", std::string()) + "\n";
      return;
    }
    if (!j.contains("value") || !j["value"].is_number()) return;
    PeerFigure p;
    p.value = j["value"].get<double>();
    p.unit = j.value("unit", "");
    p.peer = j.value("peer", "peer");
    p.median_ms = j.value("median_ms", 0.0);
    p.min_ms = j.value("min_ms", 0.0);
    out[name] = p;
  };
  while (std::fgets(buf, sizeof buf, f)) {
    line += buf;
    if (!line.empty() && line.back() == '\n') {
      line.pop_back();
      take(line);
      line.clear();
    }
  }
  take(line);
  const int status = pclose(f);
  if (status != 0 && log) *log += "peer: '" + cmd + "' exited with status " + std::to_string(status) + "\n";
  PONY_CHECK(!(status != 0 && out.empty() && WIFEXITED(status) && WEXITSTATUS(status) == 127),
             "cannot run the peer interpreter '", python, "'");
  return out;
}

}  // namespace pony::bench
