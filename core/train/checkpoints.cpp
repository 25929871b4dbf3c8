// checkpoints.cpp: see checkpoints.h.
#include "core/train/checkpoints.h"

#include <unistd.h>

#include <algorithm>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <regex>
#include <sstream>

#include <nlohmann/json.hpp>

#include "autodiff/error.h"
#include "core/data/dataset_format.h"
#include "nn/checkpoint.h"

namespace pony::train {

namespace fs = std::filesystem;
using json = nlohmann::ordered_json;

namespace {

std::string step_stem(int64_t iter) {
  char buf[40];
  std::snprintf(buf, sizeof buf, "step_%08lld", static_cast<long long>(iter));
  return buf;
}

std::string hex64(uint64_t v) {
  char buf[20];
  std::snprintf(buf, sizeof buf, "%016llx", static_cast<unsigned long long>(v));
  return buf;
}

uint64_t parse_hex64(const std::string& s, const fs::path& where, const char* field) {
  PONY_CHECK(s.size() == 16 && s.find_first_not_of("0123456789abcdef") == std::string::npos, where.string(),
             ": field '", field, "' must be 16 lowercase hex digits, got '", s, "'");
  return std::stoull(s, nullptr, 16);
}

// The iteration in a "step_<digits>" stem, or -1.
int64_t stem_iter(const std::string& stem) {
  static const std::regex re("step_([0-9]{1,18})");
  std::smatch m;
  return std::regex_match(stem, m, re) ? std::stoll(m[1].str()) : -1;
}

CheckpointInfo read_sidecar(const fs::path& sidecar) {
  std::ifstream in(sidecar);
  PONY_CHECK(in.good(), sidecar.string(), ": cannot read the checkpoint sidecar");
  std::stringstream ss;
  ss << in.rdbuf();
  json j = json::parse(ss.str(), nullptr, false);
  PONY_CHECK(!j.is_discarded() && j.is_object(), sidecar.string(), ": not a JSON object (truncated sidecar?)");
  auto need = [&](const char* k, bool ok) {
    PONY_CHECK(j.contains(k) && ok, sidecar.string(), ": field '", k, "' missing or of the wrong type");
  };
  need("iter", j.contains("iter") && j["iter"].is_number_integer());
  need("file", j.contains("file") && j["file"].is_string());
  need("bytes", j.contains("bytes") && j["bytes"].is_number_unsigned());
  need("fnv1a64", j.contains("fnv1a64") && j["fnv1a64"].is_string());
  need("phase", j.contains("phase") && j["phase"].is_string());
  need("rng_state", j.contains("rng_state") && j["rng_state"].is_array() && j["rng_state"].size() == 4);
  // Optional, but j.value() below would throw a JSON type_error (not pony::Error) on a non-integer.
  PONY_CHECK(!j.contains("phase_begin") || j["phase_begin"].is_number_integer(), sidecar.string(),
             ": field 'phase_begin' must be an integer");
  CheckpointInfo info;
  info.sidecar = sidecar;
  info.file = sidecar.parent_path() / j["file"].get<std::string>();
  info.iter = j["iter"].get<int64_t>();
  info.phase = j["phase"].get<std::string>();
  info.phase_begin = j.value("phase_begin", int64_t(0));
  info.bytes = j["bytes"].get<uint64_t>();
  info.checksum = parse_hex64(j["fnv1a64"].get<std::string>(), sidecar, "fnv1a64");
  for (int i = 0; i < 4; ++i) {
    PONY_CHECK(j["rng_state"][i].is_string(), sidecar.string(), ": field 'rng_state' must hold hex strings");
    info.rng_state[size_t(i)] = parse_hex64(j["rng_state"][i].get<std::string>(), sidecar, "rng_state");
  }
  return info;
}

}  // namespace

uint64_t file_checksum(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  PONY_CHECK(in.good(), path.string(), ": cannot open for checksumming");
  uint64_t h = 0xcbf29ce484222325ull;
  std::vector<char> buf(size_t(1) << 20);
  while (in) {
    in.read(buf.data(), std::streamsize(buf.size()));
    const std::streamsize n = in.gcount();
    for (std::streamsize i = 0; i < n; ++i) {
      h ^= uint64_t(static_cast<unsigned char>(buf[size_t(i)]));
      h *= 0x100000001b3ull;
    }
  }
  PONY_CHECK(in.eof(), path.string(), ": read error while checksumming");
  return h;
}

Checkpoints::Checkpoints(fs::path dir, int keep, Warn warn) : dir_(std::move(dir)), keep_(keep), warn_(std::move(warn)) {
  std::error_code ec;
  fs::create_directories(dir_, ec);
  PONY_CHECK(fs::is_directory(dir_), "checkpoints: cannot create ", dir_.string(), ": ", ec.message());
  if (!warn_) warn_ = [](const std::string& m) { std::cerr << "warning: " << m << "\n"; };
}

CheckpointInfo Checkpoints::verify(const fs::path& file) {
  fs::path sidecar = file;
  sidecar.replace_extension(".json");
  PONY_CHECK(fs::exists(sidecar), file.string(), ": incomplete checkpoint (no sidecar ", sidecar.filename().string(),
             ")");
  CheckpointInfo info = read_sidecar(sidecar);
  PONY_CHECK(info.file.filename() == file.filename(), sidecar.string(), ": names file ", info.file.filename().string(),
             ", expected ", file.filename().string());
  std::error_code ec;
  const uint64_t size = fs::file_size(file, ec);
  PONY_CHECK(!ec, file.string(), ": checkpoint missing or unreadable (", ec.message(), ")");
  PONY_CHECK(size == info.bytes, file.string(), ": truncated or altered checkpoint: ", size, " bytes, the sidecar says ",
             info.bytes);
  const uint64_t sum = file_checksum(file);
  PONY_CHECK(sum == info.checksum, file.string(), ": corrupt checkpoint: checksum ", hex64(sum), ", the sidecar says ",
             hex64(info.checksum));
  info.file = file;
  return info;
}

CheckpointInfo Checkpoints::save(const ParamStore& store, const Adam* optim, int64_t iter, const Rng& rng,
                                 const std::string& phase, int64_t phase_begin, const std::string& config_json) {
  const std::string stem = step_stem(iter);
  const fs::path file = dir_ / (stem + ".safetensors");
  const fs::path sidecar = dir_ / (stem + ".json");
  // A stale sidecar from an earlier attempt at this step must not vouch for the new file.
  std::error_code ec;
  fs::remove(sidecar, ec);
  remove_temporaries();
  save_checkpoint(file.string(), store, optim, iter, rng, config_json);
  CheckpointInfo info;
  try {
    info = vouch_for(file, sidecar, optim, iter, rng, phase, phase_begin);
  } catch (const std::exception& e) {
    // The file is complete but nothing vouches for it: remove it (and the sidecar's temporary)
    // so that a full disk gets its space back and the next start sees no incomplete step.
    fs::remove(sidecar, ec);
    fs::remove(file, ec);
    remove_temporaries();
    throw Error(file.string() + ": checkpoint not written (" + e.what() + "); the previous checkpoints are unchanged");
  }
  prune();
  point_last(file);
  return info;
}

void Checkpoints::remove_temporaries() const {
  // A kill inside a write leaves these (safetensors: step_<iter>.safetensors.tmp-<pid>-<n>;
  // sidecar: step_<iter>.tmp.json; pointer: last.tmp-<pid> or last.tmp). One process writes a run's
  // checkpoints, so any temporary seen here is stale.
  std::error_code ec;
  std::vector<fs::path> stale;
  for (const auto& e : fs::directory_iterator(dir_, ec)) {
    const std::string name = e.path().filename().string();
    const bool ours = name.rfind("step_", 0) == 0 || name.rfind("last.tmp", 0) == 0;
    if (ours && name.find(".tmp") != std::string::npos) stale.push_back(e.path());
  }
  for (const fs::path& p : stale) fs::remove(p, ec);
}

CheckpointInfo Checkpoints::vouch_for(const fs::path& file, const fs::path& sidecar, const Adam* optim, int64_t iter,
                                      const Rng& rng, const std::string& phase, int64_t phase_begin) {
  CheckpointInfo info;
  info.file = file;
  info.sidecar = sidecar;
  info.iter = iter;
  info.phase = phase;
  info.phase_begin = phase_begin;
  info.bytes = fs::file_size(file);
  info.checksum = file_checksum(file);
  const auto s = rng.state();
  for (int i = 0; i < 4; ++i) info.rng_state[size_t(i)] = s[size_t(i)];

  json j;
  j["iter"] = iter;
  j["phase"] = phase;
  j["phase_begin"] = phase_begin;
  j["file"] = file.filename().string();
  j["bytes"] = info.bytes;
  j["fnv1a64"] = hex64(info.checksum);
  j["rng_state"] = json::array();
  for (uint64_t w : info.rng_state) j["rng_state"].push_back(hex64(w));
  j["optimizer"] = optim ? std::string(optim->kind()) + " state in " + file.filename().string() + " (optim.* tensors)"
                         : std::string("none");
  data::write_text_atomic(sidecar, j.dump(2) + "\n");
  return info;
}

std::vector<CheckpointInfo> Checkpoints::list() const {
  std::vector<std::pair<int64_t, fs::path>> candidates;
  std::error_code ec;
  for (const auto& e : fs::directory_iterator(dir_, ec)) {
    const fs::path p = e.path();
    if (p.extension() != ".safetensors") continue;
    const int64_t it = stem_iter(p.stem().string());
    if (it >= 0) candidates.emplace_back(it, p);
  }
  std::sort(candidates.begin(), candidates.end(), [](const auto& a, const auto& b) { return a.first > b.first; });
  std::vector<CheckpointInfo> out;
  for (const auto& [it, p] : candidates) {
    try {
      out.push_back(verify(p));
    } catch (const Error& e) {
      warn_(std::string("skipping checkpoint: ") + e.what());
    }
  }
  return out;
}

std::optional<CheckpointInfo> Checkpoints::latest() const {
  std::vector<CheckpointInfo> all = list();
  if (all.empty()) return std::nullopt;
  return all.front();
}

void Checkpoints::prune() const {
  if (keep_ <= 0) return;
  const std::vector<CheckpointInfo> all = list();
  if (all.size() <= size_t(keep_)) return;
  for (size_t i = size_t(keep_); i < all.size(); ++i) {
    std::error_code ec;
    fs::remove(all[i].sidecar, ec);  // the sidecar first: a half-pruned checkpoint is never "complete"
    fs::remove(all[i].file, ec);
  }
}

void Checkpoints::point_last(const fs::path& file) const {
  const fs::path last = last_pointer();
  const fs::path tmp = dir_ / ("last.tmp-" + std::to_string(::getpid()));
  std::error_code ec;
  fs::remove(tmp, ec);
  fs::create_symlink(file.filename(), tmp, ec);
  if (!ec) {
    fs::rename(tmp, last, ec);
    if (!ec) return;
    fs::remove(tmp);
  }
  // No symlinks here: a text file holding the name. rename() over a symlink replaces the link.
  data::write_text_atomic(last, file.filename().string() + "\n");
}

fs::path export_model(const fs::path& dir, const ParamStore& store, int64_t iter, const std::string& config_json) {
  std::error_code ec;
  fs::create_directories(dir, ec);
  PONY_CHECK(!ec && fs::is_directory(dir), "export: cannot create the model directory ", dir.string(),
             ec ? ": " + ec.message() : std::string());
  const fs::path file = dir / "model.safetensors", sidecar = dir / "model.json";
  // The old sidecar must not vouch for a half-replaced file.
  fs::remove(sidecar, ec);
  save_checkpoint(file.string(), store, nullptr, iter, Rng(0), config_json);
  try {
    Checkpoints::vouch_for(file, sidecar, nullptr, iter, Rng(0), "export", 0);
  } catch (const std::exception& e) {
    fs::remove(file, ec);
    throw Error(file.string() + ": model not written (" + e.what() + ")");
  }
  return file;
}

fs::path resolve_checkpoint(const fs::path& path) {
  fs::path p = path;
  if (fs::is_directory(p)) {
    if (fs::exists(p / "model.safetensors") || fs::exists(p / "model.json")) p = p / "model.safetensors";
    else if (fs::exists(p / "checkpoints" / "last") || fs::is_symlink(p / "checkpoints" / "last")) p = p / "checkpoints" / "last";
    else if (fs::exists(p / "last") || fs::is_symlink(p / "last")) p = p / "last";
    else
      PONY_CHECK(false, path.string(),
                 ": a directory without model.safetensors, checkpoints/last or last: not a model, run or checkpoint folder");
  }
  if (fs::is_symlink(p)) {
    fs::path target = fs::read_symlink(p);
    p = target.is_absolute() ? target : p.parent_path() / target;
  } else if (p.filename() == "last" && fs::is_regular_file(p)) {
    std::ifstream in(p);
    std::string name;
    std::getline(in, name);
    PONY_CHECK(!name.empty(), path.string(), ": empty checkpoint pointer");
    p = p.parent_path() / name;
  }
  if (p.extension() == ".json") p.replace_extension(".safetensors");
  PONY_CHECK(fs::is_regular_file(p), path.string(), ": not a checkpoint (", p.string(), " does not exist)");
  fs::path sidecar = p;
  sidecar.replace_extension(".json");
  if (fs::exists(sidecar)) Checkpoints::verify(p);
  return p;
}

}  // namespace pony::train
