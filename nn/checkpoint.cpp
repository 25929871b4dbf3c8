// checkpoint.cpp: saving and validating/restoring checkpoints; see checkpoint.h.
#include "nn/checkpoint.h"

#include <charconv>
#include <nlohmann/json.hpp>
#include <vector>

#include "nn/safetensors.h"

PONY_NS_BEGIN

namespace {

constexpr const char* kFormat = "ponymation.checkpoint";
constexpr const char* kVersion = "1";
constexpr const char* kOptimPrefix = "optim.";
constexpr int kMaxListed = 20;

DType native_dtype() { return std::is_same_v<real, float> ? DType::F32 : DType::F64; }
const char* native_scalar() { return std::is_same_v<real, float> ? "f32" : "f64"; }

std::string m_name(const std::string& p) { return std::string(kOptimPrefix) + "exp_avg." + p; }
std::string v_name(const std::string& p) { return std::string(kOptimPrefix) + "exp_avg_sq." + p; }

std::string hex16(uint64_t v) {
  static const char* digits = "0123456789abcdef";
  std::string s(16, '0');
  for (int i = 15; i >= 0; --i, v >>= 4) s[static_cast<size_t>(i)] = digits[v & 15];
  return s;
}

std::string shape_str(const std::vector<int64_t>& s) {
  std::string out = "[";
  for (size_t i = 0; i < s.size(); ++i) out += (i ? ", " : "") + std::to_string(s[i]);
  return out + "]";
}

bool same_shape(const std::vector<int64_t>& a, const Shape& b) {
  if (a.size() != static_cast<size_t>(b.ndim)) return false;
  for (int i = 0; i < b.ndim; ++i)
    if (a[static_cast<size_t>(i)] != b.dims[i]) return false;
  return true;
}

bool readable(DType d) { return d == DType::F32 || d == DType::F64 || d == DType::F16 || d == DType::BF16; }

CheckpointState parse_state(const SafeTensors& st) {
  const std::string src = "checkpoint '" + st.source() + "': ";
  auto it = st.metadata().find("format");
  PONY_CHECK(it != st.metadata().end() && it->second == kFormat, src,
             "not a ponymation checkpoint (metadata 'format' is not '", kFormat, "')");
  const std::string& version = st.metadata("format_version");
  PONY_CHECK(version == kVersion, src, "metadata 'format_version': ", version, ", this build reads ", kVersion);

  CheckpointState s;
  const std::string& iter = st.metadata("iteration");
  const auto r = std::from_chars(iter.data(), iter.data() + iter.size(), s.iteration);
  PONY_CHECK(r.ec == std::errc() && r.ptr == iter.data() + iter.size() && s.iteration >= 0, src,
             "metadata 'iteration': '", iter, "' is not a non-negative integer");

  const std::string& rng = st.metadata("rng_state");
  PONY_CHECK(rng.size() == 4 * 16 + 3, src, "metadata 'rng_state': expected 4 comma-separated 16-digit hex words");
  for (size_t k = 0; k < 4; ++k) {
    const char* b = rng.data() + 17 * k;
    const auto h = std::from_chars(b, b + 16, s.rng_state[k], 16);
    PONY_CHECK(h.ec == std::errc() && h.ptr == b + 16 && (k == 3 || b[16] == ','), src,
               "metadata 'rng_state': word ", k, " is not 16 hex digits");
  }
  s.config = st.metadata("config");
  return s;
}

}  // namespace

void save_checkpoint(const std::string& path, const ParamStore& store, const Adam* optim, int64_t iteration,
                     const Rng& rng, std::string_view config) {
  PONY_CHECK(store.finalized(), "save_checkpoint '", path, "': the ParamStore is not finalized");
  PONY_CHECK(iteration >= 0, "save_checkpoint '", path, "': negative iteration ", iteration);
  PONY_CHECK(!optim || &optim->store() == &store, "save_checkpoint '", path,
             "': the optimizer belongs to another ParamStore");
  SafeTensorsWriter w;
  w.set_metadata("format", kFormat);
  w.set_metadata("format_version", kVersion);
  w.set_metadata("iteration", std::to_string(iteration));
  const auto s = rng.state();
  w.set_metadata("rng_state", hex16(s[0]) + "," + hex16(s[1]) + "," + hex16(s[2]) + "," + hex16(s[3]));
  w.set_metadata("config", std::string(config));
  w.set_metadata("scalar", native_scalar());
  for (const Param& p : store) {
    PONY_CHECK(p.name().rfind(kOptimPrefix, 0) != 0, "save_checkpoint '", path, "': parameter '", p.name(),
               "' uses the reserved prefix '", kOptimPrefix, "'");
    w.add(p.name(), p.shape(), p.values(), native_dtype());
  }
  if (optim) {
    w.set_metadata("optim", optim->kind());
    nlohmann::ordered_json steps = nlohmann::ordered_json::object();
    for (const Param& p : store) {
      steps[p.name()] = optim->step_count(p.name());
      w.add(m_name(p.name()), p.shape(), optim->exp_avg(p.name()), native_dtype());
      w.add(v_name(p.name()), p.shape(), optim->exp_avg_sq(p.name()), native_dtype());
    }
    w.set_metadata("optim.steps", steps.dump());
  }
  w.write(path);
}

CheckpointState read_checkpoint_state(const std::string& path) { return parse_state(SafeTensors::load(path)); }

CheckpointState load_checkpoint(const std::string& path, ParamStore& store, Adam* optim, Rng* rng,
                                const std::vector<std::string>& allow_missing_prefixes) {
  PONY_CHECK(store.finalized(), "load_checkpoint '", path, "': the ParamStore is not finalized");
  PONY_CHECK(!optim || &optim->store() == &store, "load_checkpoint '", path,
             "': the optimizer belongs to another ParamStore");
  const SafeTensors st = SafeTensors::load(path);
  const std::string src = "checkpoint '" + path + "': ";
  const CheckpointState state = parse_state(st);

  // Parameters the file lacks but may lack: left as they are, values and optimizer state alike.
  auto skipped = [&](const Param& p) {
    if (st.find(p.name()) != nullptr) return false;
    for (const std::string& prefix : allow_missing_prefixes)
      if (!prefix.empty() && ParamStore::name_has_prefix(p.name(), prefix)) return true;
    return false;
  };
  std::vector<std::string> problems;
  auto check_tensor = [&](const std::string& name, const Param& p, const char* what) {
    const SafeTensorEntry* e = st.find(name);
    if (!e) {
      problems.push_back(std::string(what) + " '" + name + "' is missing from the file");
    } else if (!same_shape(e->shape, p.shape())) {
      problems.push_back(std::string(what) + " '" + name + "' has shape " + shape_str(e->shape) + " in the file, " +
                         p.shape().str() + " in the model");
    } else if (!readable(e->dtype)) {
      problems.push_back(std::string(what) + " '" + name + "' has dtype " + dtype_name(e->dtype));
    }
  };
  for (const Param& p : store)
    if (!skipped(p)) check_tensor(p.name(), p, "parameter");
  for (const SafeTensorEntry& e : st.entries()) {
    if (e.name.rfind(kOptimPrefix, 0) == 0) {
      if (!optim) continue;
      const bool m = e.name.rfind(m_name(""), 0) == 0, v = e.name.rfind(v_name(""), 0) == 0;
      // Only a matching prefix may be cut off: "optim.x" is shorter than either.
      const std::string pname = v ? e.name.substr(v_name("").size()) : m ? e.name.substr(m_name("").size()) : "";
      if (!(m || v) || !store.contains(pname))
        problems.push_back("optimizer tensor '" + e.name + "' matches no parameter of the model");
    } else if (!store.contains(e.name)) {
      problems.push_back("tensor '" + e.name + "' in the file is not a parameter of the model");
    }
  }
  nlohmann::json steps;
  if (optim) {
    auto it = st.metadata().find("optim");
    if (it == st.metadata().end()) {
      problems.push_back("the file holds no optimizer state (metadata 'optim')");
    } else {
      try {
        steps = nlohmann::json::parse(st.metadata("optim.steps"));
      } catch (const nlohmann::json::exception& e) {
        throw_error(src, "metadata 'optim.steps' is not valid JSON: ", e.what());
      }
      PONY_CHECK(steps.is_object(), src, "metadata 'optim.steps' must be a JSON object");
      for (const Param& p : store) {
        if (skipped(p)) continue;
        check_tensor(m_name(p.name()), p, "optimizer tensor");
        check_tensor(v_name(p.name()), p, "optimizer tensor");
        auto s = steps.find(p.name());
        if (s == steps.end() || !s->is_number_integer() || s->get<int64_t>() < 0)
          problems.push_back("optimizer step count of '" + p.name() + "' is missing or not a non-negative integer");
      }
    }
  }
  if (!problems.empty()) {
    std::string msg = src + "does not match the model (" + std::to_string(problems.size()) + " problem" +
                      (problems.size() == 1 ? "" : "s") + "):";
    for (size_t i = 0; i < problems.size() && i < kMaxListed; ++i) msg += "\n  " + problems[i];
    if (problems.size() > kMaxListed) msg += "\n  ... and " + std::to_string(problems.size() - kMaxListed) + " more";
    throw Error(msg);
  }

  // Everything is validated: from here on nothing can fail half-way.
  for (Param& p : store)
    if (!skipped(p)) st.read_into(p.name(), p.values());
  if (optim) {
    std::vector<real> m, v;
    for (Param& p : store) {
      if (skipped(p)) continue;
      m.resize(static_cast<size_t>(p.numel()));
      v.resize(static_cast<size_t>(p.numel()));
      st.read_into(m_name(p.name()), m);
      st.read_into(v_name(p.name()), v);
      optim->set_state(p.name(), steps[p.name()].get<int64_t>(), m, v);
    }
  }
  if (rng) rng->set_state(state.rng_state);
  return state;
}

PONY_NS_END
