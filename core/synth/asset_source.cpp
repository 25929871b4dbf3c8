// asset_source.cpp: the procedural and 0 A.D. asset sources of asset_source.h.
#include "core/synth/asset_source.h"

#include <algorithm>
#include <set>

#include "autodiff/error.h"
#include "core/synth/clip_speed.h"
#include "core/synth/gaits.h"
#include "core/synth/scene.h"
#include "core/synth/procedural_animal.h"
#include "core/zeroad/zeroad_animal.h"

namespace pony::data {

namespace {

bool parse_u64(const std::string& s, uint64_t& out) {
  if (s.empty() || s.size() > 19) return false;
  for (char c : s)
    if (c < '0' || c > '9') return false;
  out = std::stoull(s);
  return true;
}

constexpr uint64_t kTestSeedBase = 100000;

std::vector<AssetRef> procedural_refs(const std::vector<std::string>& spec, bool test, const char* what) {
  std::vector<AssetRef> out;
  uint64_t n = 0;
  if (spec.size() == 1 && parse_u64(spec[0], n)) {
    PONY_CHECK(n >= 1 && n <= 10000, "pony synth: --", what, " count ", spec[0], " not in [1, 10000]");
    for (uint64_t i = 1; i <= n; ++i) out.push_back({"", test ? kTestSeedBase + i : i});
  } else {
    for (const auto& s : spec) {
      uint64_t seed = 0;
      const std::string prefix = "procedural_";
      const std::string digits = s.rfind(prefix, 0) == 0 ? s.substr(prefix.size()) : s;
      PONY_CHECK(parse_u64(digits, seed), "pony synth: --", what, " entry '", s,
                 "' is neither a seed nor procedural_<seed> (one integer alone is a count)");
      out.push_back({"", seed});
    }
  }
  // Provisional: the rig names itself when it is made (AssetSource::load).
  for (auto& r : out) r.name = "procedural_" + std::to_string(r.seed);
  return out;
}

class ProceduralSource : public AssetSource {
 public:
  explicit ProceduralSource(std::string species) : species_(std::move(species)) {}
  std::string source() const override { return "procedural"; }
  AnimalRig load(const AssetRef& a) const override {
    ProceduralOptions o;
    o.species = species_;
    return make_procedural_animal(a.seed, o);
  }
  std::vector<std::string> clips(const AssetRef& a, const std::vector<std::string>& requested) const override {
    const auto& known = gait_names();
    std::vector<std::string> out;
    for (const auto& r : requested) {
      PONY_CHECK(std::find(known.begin(), known.end(), r) != known.end(), "pony synth: unknown gait '", r,
                 "' for procedural animals (known: ", join(known), ")");
      if (std::find(out.begin(), out.end(), r) == out.end()) out.push_back(r);
    }
    PONY_CHECK(!out.empty(), "pony synth: no clips requested for ", a.name);
    return out;
  }
  MotionClip clip(const AnimalRig& rig, const AssetRef&, const std::string& name, uint64_t seed) const override {
    return make_gait_clip(rig, name, seed);
  }
  GroundSpeed ground_speed(const AnimalRig& rig, const AssetRef&, const std::string& name, uint64_t seed,
                           const MotionClip&) const override {
    return {gait_info(rig, name, seed).ground_speed, "gait"};
  }
  std::vector<std::string> texture_variants(const AssetRef&) const override { return {}; }
  cv::Mat texture(const AssetRef& a, const std::string& variant) const override {
    throw_error("pony synth: procedural asset ", a.name, " has no texture variant '", variant, "'");
  }
  static std::string join(const std::vector<std::string>& v) {
    std::string s;
    for (const auto& x : v) s += (s.empty() ? "" : ", ") + x;
    return s;
  }

 private:
  std::string species_;
};

class ZeroAdSource : public AssetSource {
 public:
  explicit ZeroAdSource(std::filesystem::path cache) : cache_(std::move(cache)) {}
  std::string source() const override { return "0ad"; }
  AnimalRig load(const AssetRef& a) const override { return load_zeroad_animal(cache_, a.name); }
  std::vector<std::string> clips(const AssetRef& a, const std::vector<std::string>& requested) const override {
    const auto all = zeroad_clips(cache_, a.name);
    std::set<std::string> out;
    for (const auto& c : all)
      for (const auto& r : requested)
        if (c == r || c.find("_" + r) != std::string::npos) out.insert(c);
    PONY_CHECK(!out.empty(), "pony synth: asset '", a.name, "' has no clip matching --clips (it has ", all.size(),
               " clips)");
    return {out.begin(), out.end()};
  }
  MotionClip clip(const AnimalRig& rig, const AssetRef&, const std::string& name, uint64_t) const override {
    return load_zeroad_clip(cache_, name, rig);
  }
  GroundSpeed ground_speed(const AnimalRig& rig, const AssetRef&, const std::string& name, uint64_t,
                           const MotionClip& clip) const override {
    const ClipSpeedEstimate e = estimate_clip_ground_speed(rig, clip);
    if (e.ok) return {e.ground_speed, "paws"};
    return {gait_speed(name) * body_frame(rig).length, "table"};
  }
  std::vector<std::string> texture_variants(const AssetRef& a) const override {
    std::vector<std::string> out;
    for (const auto& v : zeroad_texture_variants(cache_, a.name)) out.push_back(v.first);
    return out;
  }
  cv::Mat texture(const AssetRef& a, const std::string& variant) const override {
    return load_zeroad_animal(cache_, a.name, variant).texture;
  }

 private:
  std::filesystem::path cache_;
};

}  // namespace

std::unique_ptr<AssetSource> make_procedural_source(const std::string& species) {
  return std::make_unique<ProceduralSource>(species);
}

std::unique_ptr<AssetSource> make_zeroad_source(const std::filesystem::path& cache) {
  PONY_CHECK(zeroad_cache_ready(cache), "pony synth: the 0 A.D. cache '", cache.string(),
             "' is not ready (run scripts/fetch-0ad, or set PONY_CACHE)");
  return std::make_unique<ZeroAdSource>(cache);
}

void resolve_procedural_assets(const std::vector<std::string>& train_spec, const std::vector<std::string>& test_spec,
                               bool want_test, std::vector<AssetRef>& train, std::vector<AssetRef>& test) {
  train = procedural_refs(train_spec.empty() ? std::vector<std::string>{"8"} : train_spec, false, "assets");
  const std::vector<std::string> test_default = want_test ? std::vector<std::string>{"2"} : std::vector<std::string>{};
  test = procedural_refs(test_spec.empty() ? test_default : test_spec, true, "test-assets");
  std::set<uint64_t> seen;
  for (const auto& r : train) seen.insert(r.seed);
  for (const auto& r : test)
    PONY_CHECK(!seen.count(r.seed), "pony synth: test asset ", r.name, " is also a training asset");
}

void resolve_zeroad_assets(const std::filesystem::path& cache, const std::string& species,
                           const std::vector<std::string>& train_spec, const std::vector<std::string>& test_spec,
                           bool want_test, std::vector<AssetRef>& train, std::vector<AssetRef>& test) {
  const auto all = zeroad_assets(cache, species);
  PONY_CHECK(!all.empty(), "pony synth: no 0 A.D. assets of species '", species, "' in ", cache.string());
  auto known = [&](const std::string& n) { return std::find(all.begin(), all.end(), n) != all.end(); };
  std::vector<std::string> test_names = test_spec;
  if (test_names.empty() && want_test && train_spec.empty() && all.size() >= 2) test_names = {all.back()};
  for (const auto& n : test_names)
    PONY_CHECK(known(n), "pony synth: --test-assets: no asset '", n, "' of species '", species, "' in the cache");
  std::vector<std::string> train_names = train_spec;
  if (train_names.empty())
    for (const auto& n : all)
      if (std::find(test_names.begin(), test_names.end(), n) == test_names.end()) train_names.push_back(n);
  PONY_CHECK(!train_names.empty(), "pony synth: every asset of '", species, "' is held out for testing");
  train.clear();
  test.clear();
  for (const auto& n : train_names) {
    PONY_CHECK(known(n), "pony synth: --assets: no asset '", n, "' of species '", species, "' in the cache");
    PONY_CHECK(std::find(test_names.begin(), test_names.end(), n) == test_names.end(), "pony synth: asset '", n,
               "' is both a training and a test asset");
    train.push_back({n, 0});
  }
  for (const auto& n : test_names) test.push_back({n, 0});
}

std::vector<std::string> default_clips(const std::string& source) {
  if (source == "0ad") return {"walk", "trot", "gallop", "idle"};
  return gait_names();
}

}  // namespace pony::data
