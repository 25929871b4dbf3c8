// golden.cpp: fixture loading and comparison; see golden.h.
#include "golden.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <limits>
#include <set>

#include "autodiff/error.h"

namespace pony::golden {

double rel_err(const Tensor& ours, const Tensor& ref, std::string_view what) {
  if (ours.shape() != ref.shape()) {
    ADD_FAILURE() << what << ": shape " << ours.shape().str() << ", reference " << ref.shape().str();
    return std::numeric_limits<double>::infinity();
  }
  double diff = 0, scale = 0;
  for (int64_t i = 0; i < ref.numel(); ++i) {
    diff = std::max(diff, std::abs(double(ours[i]) - double(ref[i])));
    scale = std::max(scale, std::abs(double(ref[i])));
  }
  if (std::isnan(diff)) return std::numeric_limits<double>::infinity();
  return scale > 0 ? diff / scale : diff;
}

namespace {
// PONY_GOLDEN_DIR (environment) replaces the compiled-in directory, e.g. to test freshly
// regenerated fixtures before committing them.
std::string fixture_dir() {
  const char* env = std::getenv("PONY_GOLDEN_DIR");
  return env && *env ? env : PONY_FIXTURE_DIR;
}
}  // namespace

Fixture::Fixture(std::string name)
    : name_(std::move(name)), st_(SafeTensors::load(fixture_dir() + "/" + name_ + ".safetensors")) {
  if (st_.metadata().count("config")) config_ = nlohmann::json::parse(st_.metadata("config"));
}

Fixture::~Fixture() {
  std::printf("[golden] %-22s max rel err: forward/values %.2e, gradients %.2e (vs PyTorch float64: %.2e)\n",
              name_.c_str(), max_fwd, max_grad, max_f64);
}

void Fixture::load_params(ParamStore& store, std::string_view prefix) const {
  std::set<std::string> used;
  for (Param& p : store) {
    const std::string key = std::string(prefix) + p.name();
    if (!st_.contains(key)) {
      ADD_FAILURE() << name_ << ": our parameter '" << p.name() << "' has no " << key;
      continue;
    }
    const Tensor v = st_.tensor(key);
    if (v.shape() != p.shape()) {
      ADD_FAILURE() << name_ << ": " << key << " is " << v.shape().str() << ", ours " << p.shape().str();
      continue;
    }
    p.assign(v);
    used.insert(key);
  }
  for (const SafeTensorEntry& e : st_.entries())
    if (e.name.rfind(prefix, 0) == 0 && !used.count(e.name))
      ADD_FAILURE() << name_ << ": " << e.name << " matches none of our parameters";
}

Var Fixture::input(Tape& t, const std::string& name) const {
  return t.input(st_.tensor("in." + name), st_.contains("grad.in." + name));
}

double Fixture::check(const Tensor& ours, const std::string& key, double tol) {
  const std::string what = name_ + " " + key;
  const Tensor ref = st_.tensor(key);
  const double e = rel_err(ours, ref, what);
  EXPECT_LE(e, tol) << what << " (max rel err vs PyTorch float32)";
  (tol == kForwardTol ? max_fwd : max_grad) = std::max(tol == kForwardTol ? max_fwd : max_grad, e);
  const std::string key64 = "f64." + key;
  if (st_.contains(key64)) {
    const Tensor ref64 = st_.tensor(key64);
    const double e64 = rel_err(ours, ref64, what + " (f64)");
    const double torch32 = rel_err(ref, ref64, what + " (torch f32 vs f64)");
    max_f64 = std::max(max_f64, e64);
    EXPECT_LE(e64, std::max(tol, 2 * torch32)) << what << " (max rel err vs PyTorch float64; PyTorch float32 has "
                                               << torch32 << ")";
  }
  return e;
}

void Fixture::check_layer(Tape& t, Var out, ParamStore& store, const std::vector<std::pair<std::string, Var>>& inputs) {
  check(out.value(), "out", kForwardTol);
  const Tensor seed = st_.tensor("grad_out");
  ASSERT_EQ(seed.shape(), out.shape()) << name_ << ": grad_out";
  store.zero_grad();
  t.backward(out, seed.data());
  for (const auto& [name, v] : inputs)
    if (st_.contains("grad.in." + name)) check(v.grad_tensor(), "grad.in." + name, kGradTol);
  int checked = 0;
  for (const Param& p : store) {
    const std::string key = "grad.param." + p.name();
    if (!st_.contains(key)) {
      ADD_FAILURE() << name_ << ": no " << key;
      continue;
    }
    check(p.grad_tensor(), key, kGradTol);
    ++checked;
  }
  for (const SafeTensorEntry& e : st_.entries())
    if (e.name.rfind("grad.param.", 0) == 0) --checked;
  EXPECT_EQ(checked, 0) << name_ << ": some reference parameter gradients were not compared";
}

Inputs::Inputs(const Fixture& f, Tape& t) : fixture_(f.name()) {
  for (const SafeTensorEntry& e : f.file().entries())
    if (e.name.rfind("in.", 0) == 0) vars_.emplace_back(e.name.substr(3), f.input(t, e.name.substr(3)));
}

Var Inputs::optional(const std::string& name) const {
  for (const auto& [n, v] : vars_)
    if (n == name) return v;
  return Var{};
}

Var Inputs::operator[](const std::string& name) const {
  for (const auto& [n, v] : vars_)
    if (n == name) return v;
  ADD_FAILURE() << fixture_ << ": no input in." << name;
  throw std::runtime_error(fixture_ + ": no input in." + name);
}

MLPOptions mlp_options(const nlohmann::json& c) {
  MLPOptions o;
  o.in = c["cin"], o.out = c["cout"], o.num_layers = c["num_layers"], o.hidden = c["nf"];
  return o;
}

}  // namespace pony::golden
