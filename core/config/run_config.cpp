// run_config.cpp: JSON reading and writing of RunConfig through one field list per struct (so
// the reader, the writer and the unknown-key check can never disagree), and the presets.
#include "core/config/run_config.h"

#include <array>
#include <cstdint>
#include <fstream>
#include <limits>
#include <set>
#include <sstream>
#include <type_traits>

#include <nlohmann/json.hpp>

#include "autodiff/error.h"
#include "core/config/json_integer.h"
// Generated from presets/*.json at build time (the installed library needs no source tree).
#include "core_presets/cpu_json.h"
#include "core_presets/paper_json.h"
#include "core_presets/tiny_json.h"

namespace pony::config {
namespace {

using json = nlohmann::ordered_json;

// The field lists. `v(name, member)` for values, `v.object(name, member)` for nested structs.
template <class V> void visit(V& v, SdfConfig& c) {
  v("grid_res", c.grid_res), v("grid_res_coarse", c.grid_res_coarse), v("spatial_scale", c.spatial_scale);
  v("jitter", c.jitter), v("width", c.width), v("hidden_layers", c.hidden_layers), v("frequencies", c.frequencies);
  v("symmetric", c.symmetric), v("ellipsoid_prior", c.ellipsoid_prior);
}
template <class V> void visit(V& v, FieldConfig& c) {
  v("width", c.width), v("layers", c.layers), v("frequencies", c.frequencies), v("symmetric", c.symmetric);
}
template <class V> void visit(V& v, EncoderConfig& c) {
  v("kind", c.kind), v("dino_weights", c.dino_weights), v("feature_dim", c.feature_dim);
  v("token_dim", c.token_dim), v("token_grid", c.token_grid), v("conv_width", c.conv_width);
}
template <class V> void visit(V& v, PoseConfig& c) {
  v("hypotheses", c.hypotheses), v("rot_temp_scalar", c.rot_temp_scalar), v("camera_distance", c.camera_distance);
  v("fov_y_deg", c.fov_y_deg), v("translation_limit", c.translation_limit);
  v("explore_in_pretrain", c.explore_in_pretrain), v("best_hypothesis_cap", c.best_hypothesis_cap);
  v("mirror_equivariant", c.mirror_equivariant);
}
template <class V> void visit(V& v, SkeletonConfig& c) {
  v("bones", c.bones), v("legs_to_body", c.legs_to_body), v("extra_constraints", c.extra_constraints);
}
template <class V> void visit(V& v, ArticulationConfig& c) {
  v("dim", c.dim), v("blocks", c.blocks), v("heads", c.heads), v("mlp_dim", c.mlp_dim);
  v("position_frequencies", c.position_frequencies), v("image_tokens", c.image_tokens);
  v("leg_swap", c.leg_swap);
}
template <class V> void visit(V& v, VaeConfig& c) {
  v("latent_dim", c.latent_dim), v("layers", c.layers), v("heads", c.heads), v("ff_dim", c.ff_dim);
  v("sample_scale", c.sample_scale), v("render_losses", c.render_losses);
}
template <class V> void visit(V& v, RenderConfig& c) {
  v("image_size", c.image_size), v("spp", c.spp), v("mask", c.mask), v("soft_sigma", c.soft_sigma);
}
template <class V> void visit(V& v, LossWeights& c) {
  v("mask", c.mask), v("mask_dt", c.mask_dt), v("mask_inv_dt", c.mask_inv_dt), v("rgb", c.rgb);
  v("feature", c.feature), v("feature_in_logit", c.feature_in_logit), v("logit", c.logit), v("eikonal", c.eikonal);
  v("arti_reg", c.arti_reg), v("deform_reg", c.deform_reg), v("artivel_smooth", c.artivel_smooth);
  v("campose_smooth", c.campose_smooth), v("teacher", c.teacher), v("kld", c.kld);
}
template <class V> void visit(V& v, Schedule& c) {
  v("uniform_hypotheses_until", c.uniform_hypotheses_until), v("articulation_iter", c.articulation_iter);
  v("attach_legs_iter", c.attach_legs_iter), v("arti_reg_iter", c.arti_reg_iter), v("deform_iter", c.deform_iter);
  v("fine_grid_iter", c.fine_grid_iter), v("temperature_scale", c.temperature_scale);
  v("best_hypothesis_start", c.best_hypothesis_start), v("best_hypothesis_ramp", c.best_hypothesis_ramp);
}
template <class V> void visit(V& v, PhaseConfig& c) {
  v("iterations", c.iterations), v("batch", c.batch), v("frames", c.frames), v("lr", c.lr), v("flip", c.flip);
  v("trainable", c.trainable), v("lr_groups", c.lr_groups);
}
template <class V> void visit(V& v, TrainConfig& c) {
  v("seed", c.seed), v("threads", c.threads), v("log_every", c.log_every), v("vis_every", c.vis_every);
  v("checkpoint_every", c.checkpoint_every), v("keep_checkpoints", c.keep_checkpoints);
  v.object("pretrain", c.pretrain), v.object("stage1", c.stage1), v.object("stage2", c.stage2);
}
template <class V> void visit(V& v, RunConfig& c) {
  v("preset", c.preset);
  v.object("sdf", c.sdf), v.object("deform", c.deform), v.object("texture", c.texture);
  v.object("feature_field", c.feature_field), v("light_layers", c.light_layers), v.object("encoder", c.encoder);
  v.object("pose", c.pose), v.object("skeleton", c.skeleton), v.object("articulation", c.articulation);
  v.object("vae", c.vae), v.object("render", c.render), v.object("loss", c.loss), v.object("schedule", c.schedule);
  v.object("train", c.train);
}

// Reads the keys present in a JSON object into the fields; any other key is an error.
class Reader {
 public:
  Reader(const json& object, std::string path, std::string origin)
      : object_(object), path_(std::move(path)), origin_(std::move(origin)) {
    PONY_CHECK(object_.is_object(), origin_, ": ", path_.empty() ? "the configuration" : "'" + path_ + "'",
               " must be a JSON object");
  }
  template <class T> void operator()(const char* name, T& field) {
    used_.insert(name);
    auto it = object_.find(name);
    if (it == object_.end()) return;
    read(*it, full(name), field);
  }
  template <class T> void object(const char* name, T& field) {
    used_.insert(name);
    auto it = object_.find(name);
    if (it == object_.end()) return;
    Reader inner(*it, full(name), origin_);
    visit(inner, field);
    inner.check_unknown();
  }
  void check_unknown() const {
    for (auto it = object_.begin(); it != object_.end(); ++it)
      // Keys starting with "//" are comments.
      PONY_CHECK(used_.count(it.key()) || it.key().rfind("//", 0) == 0, origin_, ": unknown field '", full(it.key()), "'");
  }

 private:
  template <class T> struct IsArray : std::false_type {};
  template <class T, size_t N> struct IsArray<std::array<T, N>> : std::true_type {};
  template <class T> struct IsStringMap : std::false_type {};
  template <class T> struct IsStringMap<std::map<std::string, T>> : std::true_type {};

  // One value at `where` (the full path, with [i] inside arrays).
  template <class T> void read(const json& v, const std::string& where, T& field) const {
    if constexpr (std::is_integral_v<T> && !std::is_same_v<T, bool>) {
      // Never nlohmann's get<int>(): it truncates 1.5, wraps 2^32 + 1, and 1e23 is undefined.
      field = require_json_integer<T>(v, origin_ + ": field '" + where + "'");
    } else if constexpr (std::is_floating_point_v<T>) {  // integers are fine where reals are expected
      PONY_CHECK(v.is_number(), origin_, ": field '", where, "' must be a number, got ", v.dump());
      field = v.template get<T>();
    } else if constexpr (IsArray<T>::value) {
      PONY_CHECK(v.is_array() && v.size() == field.size(), origin_, ": field '", where, "' must be an array of ",
                 field.size(), " values, got ", v.dump());
      T value = field;  // all or nothing
      for (size_t i = 0; i < value.size(); ++i) read(v[i], where + "[" + std::to_string(i) + "]", value[i]);
      field = value;
    } else if constexpr (IsStringMap<T>::value) {
      PONY_CHECK(v.is_object(), origin_, ": field '", where, "' must be a JSON object, got ", v.dump());
      T value;  // replaces the base's map whole: a preset's groups do not leak into a config's
      for (auto it = v.begin(); it != v.end(); ++it) read(it.value(), where + "." + it.key(), value[it.key()]);
      field = value;
    } else {
      try {
        T value = v.template get<T>();
        field = value;
      } catch (const json::exception&) {
        throw Error(origin_ + ": field '" + where + "' has the wrong type (" + v.dump() + ")");
      }
    }
  }
  std::string full(const std::string& name) const { return path_.empty() ? name : path_ + "." + name; }
  const json& object_;
  std::string path_, origin_;
  std::set<std::string> used_;
};

class Writer {
 public:
  explicit Writer(json& out) : out_(out) {}
  template <class T> void operator()(const char* name, T& field) { out_[name] = field; }
  template <class T> void object(const char* name, T& field) {
    json inner = json::object();
    Writer w(inner);
    visit(w, field);
    out_[name] = inner;
  }

 private:
  json& out_;
};

const char* preset_text(const std::string& name) {
  if (name == "paper") return kPresetPaper;
  if (name == "cpu") return kPresetCpu;
  if (name == "tiny") return kPresetTiny;
  return nullptr;
}

}  // namespace

const std::vector<std::string>& preset_names() {
  static const std::vector<std::string> names = {"paper", "cpu", "tiny"};
  return names;
}

RunConfig preset_config(const std::string& name) {
  const char* text = preset_text(name);
  if (!text) throw Error("unknown preset '" + name + "' (known: paper, cpu, tiny)");
  RunConfig config = apply_json(RunConfig{}, text, "preset " + name);
  config.preset = name;
  return config;
}

RunConfig apply_json(const RunConfig& base, const std::string& text, const std::string& origin) {
  json j;
  try {
    j = json::parse(text);
  } catch (const json::exception& e) {
    throw Error(origin + " is not valid JSON: " + e.what());
  }
  PONY_CHECK(j.is_object(), origin, ": the configuration must be a JSON object");
  RunConfig config = base;
  if (auto it = j.find("preset"); it != j.end()) {
    PONY_CHECK(it->is_string(), origin, ": field 'preset' must be a string");
    const std::string name = it->get<std::string>();
    // A preset file itself must not name a preset (no chains).
    PONY_CHECK(origin.rfind("preset ", 0) != 0, origin, ": a preset cannot name another preset");
    config = preset_config(name);
  }
  Reader reader(j, "", origin);
  visit(reader, config);
  reader.check_unknown();
  try {
    validate(config);
  } catch (const Error& e) {  // validate() cannot know the file: name it here
    throw Error(origin + ": " + e.what());
  }
  return config;
}

RunConfig load_config_file(const std::string& path) {
  std::ifstream in(path);
  PONY_CHECK(in.good(), "cannot read config file ", path);
  std::stringstream s;
  s << in.rdbuf();
  return apply_json(RunConfig{}, s.str(), path);
}

std::string to_json(const RunConfig& config) {
  json out = json::object();
  Writer w(out);
  RunConfig copy = config;
  visit(w, copy);
  return out.dump(2) + "\n";
}

void validate(const RunConfig& c) {
  auto positive = [](const char* field, double value) {
    PONY_CHECK(value > 0, "config: ", field, " must be positive, got ", value);
  };
  positive("sdf.grid_res", c.sdf.grid_res);
  positive("sdf.grid_res_coarse", c.sdf.grid_res_coarse);
  PONY_CHECK(c.sdf.grid_res % 2 == 0 && c.sdf.grid_res_coarse % 2 == 0, "config: sdf.grid_res and sdf.grid_res_coarse must be even");
  positive("sdf.spatial_scale", c.sdf.spatial_scale);
  positive("sdf.width", c.sdf.width);
  for (const auto* f : {&c.deform, &c.texture, &c.feature_field}) {
    positive("field width", f->width);
    PONY_CHECK(f->layers >= 2, "config: coordinate MLPs need at least 2 layers after the in_layer");
  }
  PONY_CHECK(c.encoder.kind == "auto" || c.encoder.kind == "dino" || c.encoder.kind == "conv",
             "config: encoder.kind must be auto, dino or conv, got '", c.encoder.kind, "'");
  PONY_CHECK(c.encoder.kind != "dino" || !c.encoder.dino_weights.empty(),
             "config: encoder.kind dino needs encoder.dino_weights");
  positive("encoder.feature_dim", c.encoder.feature_dim);
  positive("encoder.token_dim", c.encoder.token_dim);
  positive("encoder.token_grid", c.encoder.token_grid);
  PONY_CHECK(c.pose.hypotheses == 4 || c.pose.hypotheses == 1, "config: pose.hypotheses must be 4 (quadrants) or 1");
  PONY_CHECK(c.pose.best_hypothesis_cap >= 0 && c.pose.best_hypothesis_cap <= 1,
             "config: pose.best_hypothesis_cap must be in [0, 1], got ", c.pose.best_hypothesis_cap);
  positive("schedule.best_hypothesis_ramp", c.schedule.best_hypothesis_ramp);
  PONY_CHECK(c.skeleton.bones == 20, "config: skeleton.bones must be 20 (the reference heuristic)");
  // Positive before the divisibility checks: a zero divisor would trap (SIGFPE), not throw.
  positive("articulation.heads", c.articulation.heads);
  PONY_CHECK(c.articulation.image_tokens >= 0 && c.articulation.image_tokens <= 64,
             "config: articulation.image_tokens must be in 0..64 (0: none), got ", c.articulation.image_tokens);
  positive("vae.heads", c.vae.heads);
  PONY_CHECK(c.articulation.dim % c.articulation.heads == 0, "config: articulation.dim must divide by articulation.heads");
  PONY_CHECK(c.vae.latent_dim % c.vae.heads == 0, "config: vae.latent_dim must divide by vae.heads");
  positive("render.image_size", c.render.image_size);
  PONY_CHECK(c.render.spp >= 1 && c.render.spp <= 8, "config: render.spp must be in 1..8");
  PONY_CHECK(c.render.mask == "soft" || c.render.mask == "antialias", "config: render.mask must be soft or antialias");
  for (const auto* p : {&c.train.pretrain, &c.train.stage1, &c.train.stage2}) {
    PONY_CHECK(p->iterations >= 0 && p->batch >= 1 && p->frames >= 1 && p->lr > 0,
               "config: every phase needs iterations >= 0, batch >= 1, frames >= 1 and lr > 0");
    for (const auto& [prefix, lr] : p->lr_groups)
      PONY_CHECK(!prefix.empty() && lr > 0, "config: lr_groups needs parameter prefixes with positive rates, got '",
                 prefix, "': ", lr);
  }
  PONY_CHECK(c.train.stage1.trainable == "all" || c.train.stage1.trainable == "articulation",
             "config: train.stage1.trainable must be all or articulation, got '", c.train.stage1.trainable, "'");
  PONY_CHECK(c.train.stage1.frames >= 3, "config: train.stage1.frames must be at least 3 (the acceleration term)");
  positive("train.checkpoint_every", c.train.checkpoint_every);
  positive("train.keep_checkpoints", c.train.keep_checkpoints);
  positive("train.log_every", c.train.log_every);
  positive("train.vis_every", c.train.vis_every);
}

}  // namespace pony::config
