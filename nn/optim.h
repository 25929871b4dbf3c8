// optim.h: Adam and AdamW over a ParamStore, gradient clipping by global norm.
//
// Semantics are PyTorch's torch.optim.Adam / AdamW (amsgrad=False, maximize=False, the CPU
// single-tensor path), with the same defaults, the same formulas and the same rounding points
// (PyTorch's vectorised kernels may fuse a multiply-add, so agreement is to a few ulps):
//   Adam:  g += weight_decay * p                        (L2 folded into the gradient)
//   AdamW: p *= 1 - lr * weight_decay                   (decoupled decay)
//   m = lerp(m, g, 1 - beta1);  v = beta2 * v + (1 - beta2) * g * g
//   p -= lr / (1 - beta1^t) * m / (sqrt(v) / sqrt(1 - beta2^t) + eps)
// with t the parameter's own step count and the bias corrections computed in double.
// Differences from PyTorch: every parameter that is not frozen is stepped, whether or not a
// gradient reached it (as PyTorch does after zero_grad(set_to_none=False)); frozen parameters are
// skipped and their state is left as it is.
//
// Parameter groups select parameters by name prefix (see ParamStore::name_has_prefix); a parameter
// belongs to the group with the longest matching prefix, or to the default group (prefix "", the
// options' lr and weight decay). The state (exp_avg, exp_avg_sq, step) is addressed by parameter
// name for checkpoints.
#pragma once
#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <unordered_map>
#include <vector>

#include "autodiff/aligned_allocator.h"
#include "autodiff/scalar.h"
#include "nn/params.h"

PONY_NS_BEGIN

struct AdamOptions {
  double lr = 1e-3;
  double beta1 = 0.9;
  double beta2 = 0.999;
  double eps = 1e-8;
  double weight_decay = 0;  // L2, added to the gradient
};

struct AdamWOptions {
  double lr = 1e-3;
  double beta1 = 0.9;
  double beta2 = 0.999;
  double eps = 1e-8;
  double weight_decay = 1e-2;  // decoupled
};

// A group: parameters under `prefix` get their own lr and, if given, weight decay.
struct ParamGroup {
  std::string prefix;
  double lr;
  std::optional<double> weight_decay;
};

class Adam {
 public:
  struct Group {
    std::string prefix;  // "" for the default group
    double lr;
    double weight_decay;
  };

  // The store must be finalized. Errors: a group prefix matching no parameter, two groups with
  // the same prefix, invalid hyper-parameters (as PyTorch rejects them).
  Adam(ParamStore& store, const AdamOptions& options = {}, std::vector<ParamGroup> groups = {});
  virtual ~Adam() = default;
  Adam(const Adam&) = delete;
  Adam& operator=(const Adam&) = delete;

  void step();
  void zero_grad() { store_->zero_grad(); }

  bool decoupled_weight_decay() const { return decoupled_; }
  const char* kind() const { return decoupled_ ? "adamw" : "adam"; }
  double beta1() const { return beta1_; }
  double beta2() const { return beta2_; }
  double eps() const { return eps_; }

  // groups()[0] is the default group; the others follow in the order given. lr and weight_decay
  // may be changed between steps (learning-rate schedules).
  std::vector<Group>& groups() { return groups_; }
  const std::vector<Group>& groups() const { return groups_; }
  Group& group(std::string_view prefix);
  const Group& group_of(const Param& p) const;

  // State by parameter name. set_state checks sizes and a non-negative step.
  int64_t step_count(std::string_view name) const;
  std::span<const real> exp_avg(std::string_view name) const;
  std::span<const real> exp_avg_sq(std::string_view name) const;
  void set_state(std::string_view name, int64_t step, std::span<const real> exp_avg,
                 std::span<const real> exp_avg_sq);
  ParamStore& store() const { return *store_; }

 protected:
  Adam(ParamStore& store, const AdamOptions& options, std::vector<ParamGroup> groups, bool decoupled);

 private:
  size_t index_of(std::string_view name, const char* what) const;
  ParamStore* store_;
  bool decoupled_;
  double beta1_, beta2_, eps_;
  std::vector<Group> groups_;
  std::vector<Param*> params_;       // registration order
  std::vector<int32_t> group_index_;  // per parameter
  std::vector<int64_t> steps_;        // per parameter
  std::unordered_map<std::string, size_t> index_;
  // Same layout as the store's buffers.
  std::vector<real, AlignedAllocator<real>> exp_avg_, exp_avg_sq_;
};

class AdamW : public Adam {
 public:
  AdamW(ParamStore& store, const AdamWOptions& options = {}, std::vector<ParamGroup> groups = {});
};

// torch.nn.utils.clip_grad_norm_ over every parameter that is not frozen: the total norm of all
// gradients taken together (norm_type > 0, or INFINITY for the max norm), then every gradient is
// scaled by min(1, max_norm / (total + 1e-6)). Returns the total norm before clipping. A
// non-finite total is returned as it is and scales the gradients by 0 (or NaN), as PyTorch does
// with error_if_nonfinite=False. Deterministic: the sum is taken in fixed blocks, in double.
double clip_grad_norm(ParamStore& store, double max_norm, double norm_type = 2.0);

// The same total norm without clipping.
double grad_norm(const ParamStore& store, double norm_type = 2.0);

PONY_NS_END
