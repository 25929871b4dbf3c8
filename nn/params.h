// params.h: ParamStore, the registry of a model's named parameters.
//
// Every parameter lives in ONE contiguous value buffer and ONE contiguous gradient buffer, so a
// data-parallel all-reduce, a global gradient norm or zeroing is one call over values()/grads().
// Names are hierarchical, dot-separated ("articulation.blocks.0.attn.qkv.weight"); checkpoints,
// freezing and optimizer groups all address parameters by these names or by a prefix of them.
//
// Lifetime, two phases: modules add() their parameters (values are initialised immediately, in
// registration order, so a seeded initialiser gives the same bits every run), then finalize()
// allocates the gradient buffer and fixes the layout. Only after finalize() can pointers be taken
// (Param::value(), bind(), values()); from then on the buffers never move and add() is an error.
// Each parameter starts on a 64-byte boundary; the padding between parameters stays zero in both
// buffers, so whole-buffer reductions are unaffected by it.
#pragma once
#include <cstdint>
#include <deque>
#include <functional>
#include <span>
#include <string>
#include <string_view>
#include <unordered_map>
#include <vector>

#include "autodiff/aligned_allocator.h"
#include "autodiff/scalar.h"
#include "autodiff/shape.h"
#include "autodiff/tape.h"
#include "autodiff/tensor.h"

PONY_NS_BEGIN

class ParamStore;

// Fills a new parameter's values (numel of them) when it is added.
using ParamInit = std::function<void(std::span<real>)>;

namespace init {
ParamInit zeros();
ParamInit constant(real v);
ParamInit normal(Rng& rng, real stddev);              // N(0, stddev^2)
ParamInit uniform(Rng& rng, real lo, real hi);        // U[lo, hi)
}  // namespace init

class Param {
 public:
  const std::string& name() const { return name_; }
  const Shape& shape() const { return shape_; }
  int64_t numel() const { return shape_.numel(); }
  // Position of the first element in the store's values()/grads() spans.
  int64_t offset() const { return offset_; }
  bool frozen() const { return frozen_; }

  // Pointers into the store's buffers; only after ParamStore::finalize().
  real* value();
  const real* value() const;
  real* grad();
  const real* grad() const;
  std::span<real> values() { return {value(), static_cast<size_t>(numel())}; }
  std::span<const real> values() const { return {value(), static_cast<size_t>(numel())}; }
  std::span<real> grads() { return {grad(), static_cast<size_t>(numel())}; }
  std::span<const real> grads() const { return {grad(), static_cast<size_t>(numel())}; }

  Tensor value_tensor() const;  // copies
  Tensor grad_tensor() const;
  // Overwrites the values; `t` must have this parameter's shape.
  void assign(const Tensor& t);

 private:
  friend class ParamStore;
  ParamStore* store_ = nullptr;
  std::string name_;
  Shape shape_;
  int64_t offset_ = 0;
  bool frozen_ = false;
};

// Adds parameters under a name prefix, so a module does not need to know where it sits:
//   ParamScope s = store.scope("articulation.blocks").scope("0");
//   s.add("attn.qkv.weight", ...)  -> "articulation.blocks.0.attn.qkv.weight"
class ParamScope {
 public:
  ParamScope(ParamStore& store, std::string prefix);
  ParamScope scope(std::string_view name) const;
  // The full name of `leaf` inside this scope.
  std::string full_name(std::string_view leaf) const;
  Param& add(std::string_view name, const Shape& shape, const ParamInit& init = {});
  Param& add(std::string_view name, const Tensor& init);
  Param& get(std::string_view name) const;
  ParamStore& store() const { return *store_; }
  const std::string& prefix() const { return prefix_; }

 private:
  ParamStore* store_;
  std::string prefix_;
};

class ParamStore {
 public:
  ParamStore() = default;
  // Params point back at their store, so it stays where it was made.
  ParamStore(const ParamStore&) = delete;
  ParamStore& operator=(const ParamStore&) = delete;

  // Registers a parameter. Without an initialiser the values are zero. Errors: invalid or duplicate
  // name, add after finalize(). The returned reference stays valid for the store's lifetime.
  Param& add(std::string_view name, const Shape& shape, const ParamInit& init = {});
  Param& add(std::string_view name, const Tensor& init);
  ParamScope scope(std::string_view prefix) { return ParamScope(*this, std::string(prefix)); }

  // Allocates the gradient buffer (zeroed) and fixes the layout. Idempotent.
  void finalize();
  bool finalized() const { return finalized_; }

  Param& get(std::string_view name);
  const Param& get(std::string_view name) const;
  Param* find(std::string_view name);
  const Param* find(std::string_view name) const;
  bool contains(std::string_view name) const { return find(name) != nullptr; }

  // In registration order.
  size_t size() const { return params_.size(); }
  auto begin() { return params_.begin(); }
  auto end() { return params_.end(); }
  auto begin() const { return params_.begin(); }
  auto end() const { return params_.end(); }
  // Parameters whose name is `prefix` or starts with `prefix` + "."; "" selects all.
  std::vector<Param*> under(std::string_view prefix);
  static bool name_has_prefix(std::string_view name, std::string_view prefix);

  // Frozen parameters get no gradient from bind() and are skipped by optimizers and clipping.
  // Both return the number of parameters affected and throw if the prefix matches none (typos).
  // Freezing zeroes the parameter's gradient.
  int freeze(std::string_view prefix);
  int unfreeze(std::string_view prefix);

  void zero_grad();
  // The whole buffers, padding included (after finalize()).
  std::span<real> values();
  std::span<const real> values() const;
  std::span<real> grads();
  std::span<const real> grads() const;
  int64_t numel() const;  // sum of parameter sizes, without padding

  // A leaf on `tape` that reads the parameter in place and adds into its gradient, or replaces
  // it when the tape's set_param_grad is ParamGrad::kOverwrite (none when frozen).
  Var bind(Tape& tape, Param& p);
  Var bind(Tape& tape, std::string_view name) { return bind(tape, get(name)); }

 private:
  friend class Param;
  void check_finalized(const char* what) const;
  std::deque<Param> params_;  // deque: references survive later add()s
  std::unordered_map<std::string, Param*> by_name_;
  std::vector<real, AlignedAllocator<real>> values_;
  std::vector<real, AlignedAllocator<real>> grads_;
  bool finalized_ = false;
};

PONY_NS_END
