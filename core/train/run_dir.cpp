// run_dir.cpp: see run_dir.h.
#include "core/train/run_dir.h"

#include <cmath>
#include <fstream>
#include <map>
#include <set>
#include <sstream>

#include <nlohmann/json.hpp>

#include "autodiff/error.h"
#include "core/config/run_config.h"
#include "core/data/dataset_format.h"

namespace pony::train {

namespace fs = std::filesystem;
using json = nlohmann::ordered_json;

namespace {

// Leaf values by dotted path ("train.stage1.iterations"); arrays are leaves.
void flatten(const json& j, const std::string& prefix, std::map<std::string, std::string>& out) {
  if (j.is_object()) {
    for (auto it = j.begin(); it != j.end(); ++it)
      flatten(it.value(), prefix.empty() ? it.key() : prefix + "." + it.key(), out);
  } else {
    out[prefix] = j.dump();
  }
}

bool may_differ(const std::string& path) {
  static const std::set<std::string> kFree = {
      "train.log_every",         "train.vis_every",          "train.checkpoint_every", "train.keep_checkpoints",
      "train.threads",           "train.pretrain.iterations", "train.stage1.iterations", "train.stage2.iterations"};
  return kFree.count(path) > 0 || path.rfind("//", 0) == 0;
}

json parse_config(const std::string& text, const char* which) {
  try {
    return json::parse(text);
  } catch (const std::exception& e) {
    PONY_CHECK(false, "config_differences: the ", which, " configuration is not JSON: ", e.what());
  }
  return {};
}

}  // namespace

std::string log_record_to_json(const LogRecord& r) {
  json j;
  j["iter"] = r.iter;
  j["phase"] = r.phase;
  json losses = json::object();
  for (const auto& [k, v] : r.losses) losses[k] = v;  // non-finite values become null
  j["losses"] = losses;
  j["lr"] = r.lr;
  if (!r.lr_groups.empty()) {
    json groups = json::object();
    for (const auto& [prefix, lr] : r.lr_groups) groups[prefix] = lr;
    j["lr_groups"] = groups;
  }
  j["sec_per_iter"] = r.sec_per_iter;
  if (!r.skipped.empty()) j["skipped"] = r.skipped;
  return j.dump();
}

std::vector<LogRecord> read_log(const fs::path& path) {
  std::vector<LogRecord> out;
  std::ifstream in(path);
  if (!in) return out;
  std::string line;
  while (std::getline(in, line)) {
    if (line.empty()) continue;
    json j = json::parse(line, nullptr, false);
    if (j.is_discarded() || !j.is_object() || !j.contains("iter") || !j["iter"].is_number_integer()) continue;
    LogRecord r;
    r.iter = j["iter"].get<int64_t>();
    r.phase = j.value("phase", "");
    if (j.contains("losses") && j["losses"].is_object())
      for (auto it = j["losses"].begin(); it != j["losses"].end(); ++it)
        r.losses.emplace_back(it.key(), it.value().is_number() ? it.value().get<double>() : std::nan(""));
    r.lr = j.value("lr", 0.0);
    if (j.contains("lr_groups") && j["lr_groups"].is_object())
      for (auto it = j["lr_groups"].begin(); it != j["lr_groups"].end(); ++it)
        if (it.value().is_number()) r.lr_groups.emplace_back(it.key(), it.value().get<double>());
    r.sec_per_iter = j.value("sec_per_iter", 0.0);
    r.skipped = j.value("skipped", "");
    out.push_back(std::move(r));
  }
  return out;
}

std::vector<std::string> config_differences(const std::string& old_json, const std::string& new_json) {
  std::map<std::string, std::string> a, b;
  flatten(parse_config(old_json, "run's"), "", a);
  flatten(parse_config(new_json, "new"), "", b);
  std::vector<std::string> diffs;
  for (const auto& [k, v] : a) {
    if (may_differ(k)) continue;
    auto it = b.find(k);
    if (it == b.end()) diffs.push_back(k + ": " + v + " -> (absent)");
    else if (it->second != v) diffs.push_back(k + ": " + v + " -> " + it->second);
  }
  for (const auto& [k, v] : b)
    if (!may_differ(k) && a.count(k) == 0) diffs.push_back(k + ": (absent) -> " + v);
  return diffs;
}

RunDir::RunDir(fs::path root, std::string config_json) : root_(std::move(root)), config_json_(std::move(config_json)) {}

void RunDir::make_dirs() const {
  for (const fs::path& d : {root_, checkpoints(), plots(), vis()}) {
    std::error_code ec;
    fs::create_directories(d, ec);
    PONY_CHECK(!ec && fs::is_directory(d), "run directory: cannot create ", d.string(), ": ", ec.message());
  }
}

RunDir RunDir::create(const fs::path& root, const std::string& config_json) {
  PONY_CHECK(!fs::exists(root / "config.json"), "run directory ", root.string(),
             " already holds a run (config.json): resume it or choose another output directory");
  parse_config(config_json, "new");
  RunDir r(root, config_json);
  r.make_dirs();
  data::write_text_atomic(r.config_path(), config_json);
  return r;
}

RunDir RunDir::resume(const fs::path& root, const std::string& config_json) {
  const fs::path cfg = root / "config.json";
  std::ifstream in(cfg);
  PONY_CHECK(in.good(), "resume: ", cfg.string(), " not found: ", root.string(), " is not a run directory");
  std::stringstream ss;
  ss << in.rdbuf();
  // A run written by an older version lacks the fields added since: read through the current
  // defaults, they compare equal unless the new configuration changes them.
  json stored = json::parse(config::to_json(config::RunConfig{}));
  stored.merge_patch(parse_config(ss.str(), "run's"));
  const std::vector<std::string> diffs = config_differences(stored.dump(), config_json);
  if (!diffs.empty()) {
    std::string msg;
    for (size_t i = 0; i < diffs.size() && i < 20; ++i) msg += "\n  " + diffs[i];
    if (diffs.size() > 20) msg += "\n  ... and " + std::to_string(diffs.size() - 20) + " more";
    PONY_CHECK(false, "resume: the configuration differs from ", cfg.string(), " in ", diffs.size(),
               " field(s) that change training (only train.log_every, vis_every, checkpoint_every, "
               "keep_checkpoints, threads and phase iterations may change):",
               msg);
  }
  RunDir r(root, config_json);
  r.make_dirs();
  data::write_text_atomic(r.config_path(), config_json);
  return r;
}

RunDir RunDir::open(const fs::path& root, const std::string& config_json) {
  return fs::exists(root / "config.json") ? resume(root, config_json) : create(root, config_json);
}

void RunDir::append_log(const LogRecord& r) const {
  std::ofstream out(log_path(), std::ios::app);
  PONY_CHECK(out.good(), "cannot open ", log_path().string(), " for appending");
  out << log_record_to_json(r) << '\n';
  out.flush();
  PONY_CHECK(out.good(), "cannot write ", log_path().string());
}

void RunDir::truncate_log(int64_t iter) const {
  if (!fs::exists(log_path())) return;
  std::string text;
  for (const LogRecord& r : read_log())
    if (r.iter <= iter) text += log_record_to_json(r) + "\n";
  data::write_text_atomic(log_path(), text);
}

}  // namespace pony::train
