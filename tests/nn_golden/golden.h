// golden.h: loading a PyTorch golden fixture (tests/fixtures/<name>.safetensors, layout in
// make_fixtures.py) and comparing our tensors with its reference tensors.
//
// The metric everywhere: err(ours, ref) = max_i |ours_i - ref_i| / max_i |ref_i|, the largest
// error relative to the reference tensor's largest magnitude (a per-element relative error would
// blow up on elements that are near zero only by cancellation). Forward outputs must be within
// kForwardTol, gradients and optimiser results within kGradTol / kOptimTol of PyTorch's float32
// results. Against PyTorch's float64 run we ask for no more than the tolerance or twice PyTorch's
// own float32 error, whichever is larger (the harmonic embedding of points at |w x| ~ 400 has an
// argument rounding error of ~1e-5 in any float32 implementation).
#pragma once
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <map>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "autodiff/tape.h"
#include "nn/mlp.h"
#include "nn/params.h"
#include "nn/safetensors.h"

namespace pony::golden {

constexpr double kForwardTol = 1e-5;
constexpr double kGradTol = 1e-4;
constexpr double kOptimTol = 1e-5;

// max |a - b| / max |b|; a failure (and +inf) when the shapes differ.
double rel_err(const Tensor& ours, const Tensor& ref, std::string_view what);

class Fixture {
 public:
  // Loads <dir>/<name>.safetensors, dir = $PONY_GOLDEN_DIR or the compiled-in PONY_FIXTURE_DIR
  // (a pony::Error naming the path if it is missing).
  explicit Fixture(std::string name);
  const std::string& name() const { return name_; }
  const SafeTensors& file() const { return st_; }
  bool has(std::string_view key) const { return st_.contains(key); }
  Tensor operator[](std::string_view key) const { return st_.tensor(key); }
  const nlohmann::json& config() const { return config_; }

  // Assigns every "<prefix><name>" tensor to the store's parameter <name> (store finalized) and
  // fails the test if either side has a name the other lacks.
  void load_params(ParamStore& store, std::string_view prefix = "param.") const;
  // "in.<name>" as a tape input, requiring a gradient when the fixture has "grad.in.<name>".
  Var input(Tape& t, const std::string& name) const;

  // Compares `ours` with the reference `key` (and "f64.<key>" if present) at `tol`; records the
  // error for the summary. Returns the float32 error.
  double check(const Tensor& ours, const std::string& key, double tol);
  // The standard layer check after a forward: out vs "out", then backward with "grad_out" and every
  // input's and parameter's gradient. inputs: (name, Var) for the "in.<name>" Vars.
  void check_layer(Tape& t, Var out, ParamStore& store, const std::vector<std::pair<std::string, Var>>& inputs);

  // Largest recorded error of forward (and optimiser value) / gradient checks, and of any check
  // against the float64 references (printed by the destructor).
  double max_fwd = 0, max_grad = 0, max_f64 = 0;
  ~Fixture();

 private:
  std::string name_;
  SafeTensors st_;
  nlohmann::json config_;
};

// Every "in.<name>" tensor of a fixture as a tape input (Fixture::input), by name, so that a test
// names only the inputs its forward uses and the gradient check covers all of them.
class Inputs {
 public:
  Inputs(const Fixture& f, Tape& t);
  // The input `name`; fails the test (and throws) when the fixture has none.
  Var operator[](const std::string& name) const;
  // The input `name`, or an empty Var (an absent optional input such as a mask).
  Var optional(const std::string& name) const;
  const std::vector<std::pair<std::string, Var>>& all() const { return vars_; }

 private:
  std::string fixture_;
  std::vector<std::pair<std::string, Var>> vars_;
};

// A module built on the root scope of its own store (so its parameter names are the fixture's
// state_dict names) with the fixture's parameters loaded. make(config, scope, rng) builds it; the
// rng only fills initial values that load_params then replaces.
template <class Module>
struct LoadedModule {
  template <class Make>
  LoadedModule(const Fixture& f, Make&& make) : module(std::forward<Make>(make)(f.config(), store.scope(""), rng)) {
    store.finalize();
    f.load_params(store);
  }
  ParamStore store;
  Rng rng{1};
  Module module;
};

// The standard golden layer test of fixture `name`: the module of make (see LoadedModule), its
// output forward(tape, module, inputs), then Fixture::check_layer over every input and parameter.
template <class Make, class Forward>
void check_module(const std::string& name, Make&& make, Forward&& forward) {
  SCOPED_TRACE(name);
  Fixture f(name);
  using Module = decltype(make(f.config(), std::declval<ParamScope>(), std::declval<Rng&>()));
  LoadedModule<Module> m(f, std::forward<Make>(make));
  Tape t;
  const Inputs in(f, t);
  f.check_layer(t, forward(t, m.module, in), m.store, in.all());
}

// MLPOptions of a fixture config with the reference MLP's keys (cin, cout, num_layers, nf).
MLPOptions mlp_options(const nlohmann::json& config);

}  // namespace pony::golden
