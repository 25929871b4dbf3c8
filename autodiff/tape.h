// tape.h: the tape that records tensor operations and differentiates them in reverse.
//
// A Tape is a linear list of Nodes. Each op appends one node holding its output value (in the
// tape's arena), the ids of its inputs, a function pointer for its backward and a small block of
// POD attributes. backward() sweeps the list from the end with a plain loop: no recursion, so a
// forward pass of 10^6 ops is fine. Gradients are allocated lazily (zeroed) the first time
// something flows into a node and accumulate, so a value used twice gets both contributions.
//
// Parameters live outside the tape: tape.param(value, grad) records a leaf that reads the
// parameter's storage and accumulates into its gradient buffer. With ParamGrad::kOverwrite the
// buffer need not be zeroed first (PyTorch's zero_grad(set_to_none=True)): backward() replaces
// its contents with this tape's gradient, the first op to reach it writing instead of adding, and
// zeroes it if nothing does. clear() drops all nodes and recycles the arena; a step that repeats
// the previous one allocates nothing on the heap.
//
// Writing an op (see ops_elementwise.cpp for the pattern):
//   Var out = tape.record("name", out_shape, {a, b}, &backward_fn);   // allocates out.value
//   ... compute out.data() from a.data(), b.data() ...
//   tape.attrs<MyAttrs>(out) = {...};   // optional, POD, at most Node::kAttrBytes
// and backward_fn(Tape& t, const Node& n) reads n.grad and adds into t.grad_of(input id), which
// returns nullptr for inputs that do not need a gradient.
#pragma once
#include <cstdint>
#include <cstring>
#include <initializer_list>
#include <span>
#include <type_traits>
#include <vector>

#include "autodiff/arena.h"
#include "autodiff/scalar.h"
#include "autodiff/shape.h"
#include "autodiff/tensor.h"

PONY_NS_BEGIN

class Tape;
struct Node;
using BackwardFn = void (*)(Tape& tape, const Node& node);

// How a parameter's gradient buffer receives this tape's gradient (Tape::param).
enum class ParamGrad : uint8_t {
  kAccumulate,  // added to what the buffer holds (zero it before the step)
  kOverwrite,   // backward() replaces the contents; before it, the buffer holds what it held
};

struct Node {
  static constexpr int kAttrBytes = 48;
  Shape shape;
  real* value = nullptr;
  real* grad = nullptr;              // null until a gradient reaches this node
  BackwardFn backward = nullptr;     // null for leaves and for nodes that need no gradient
  const char* op = "";               // static string, for errors and debugging
  int32_t in_begin = 0;              // inputs are tape.input_ids_[in_begin, in_begin + in_count)
  int32_t in_count = 0;
  bool requires_grad = false;
  bool external_grad = false;        // grad points into a parameter's buffer
  uint8_t part = 0;                  // profile::Part current when recorded (autodiff/profile.h)
  alignas(16) unsigned char attrs[kAttrBytes];
  int64_t numel() const { return shape.numel(); }
};

// A handle to a node on a tape. Cheap to copy; valid until the tape is cleared.
struct Var {
  Tape* tape = nullptr;
  int32_t id = -1;

  bool valid() const { return tape != nullptr && id >= 0; }
  const Node& node() const;
  const Shape& shape() const { return node().shape; }
  int64_t numel() const { return node().numel(); }
  int ndim() const { return node().shape.ndim; }
  real* data() const { return node().value; }
  // The gradient after backward(); null when no gradient reached this node.
  const real* grad() const { return node().grad; }
  bool requires_grad() const { return node().requires_grad; }
  real item() const;
  Tensor value() const;        // copy of the value
  Tensor grad_tensor() const;  // copy of the gradient (zeros if none reached it)
};

class Tape {
 public:
  explicit Tape(size_t arena_chunk_bytes = size_t(1) << 22);
  Tape(const Tape&) = delete;
  Tape& operator=(const Tape&) = delete;

  // Leaves.
  Var constant(const Tensor& t);                              // copied; no gradient
  Var constant(const Shape& shape, const real* data);         // copied; no gradient
  Var scalar(real v);                                         // 0-dim constant
  Var input(const Tensor& t, bool requires_grad = true);      // copied; gradient kept on the tape
  // A parameter: reads `value` in place; its gradient goes into `grad` (same numel) as `mode` says,
  // by default as set_param_grad() says. In kOverwrite mode a second binding of the same buffers
  // returns the first Var (two leaves sharing a buffer could not both overwrite it); binding
  // `grad` with other values is an error. Do not bind one buffer in both modes on one tape.
  Var param(const Shape& shape, const real* value, real* grad) { return param(shape, value, grad, param_grad_); }
  Var param(const Shape& shape, const real* value, real* grad, ParamGrad mode);
  Var param(const Tensor& value, Tensor& grad) { return param(value, grad, param_grad_); }
  Var param(const Tensor& value, Tensor& grad, ParamGrad mode);
  // The mode of param() calls that name none (ParamStore::bind's), kAccumulate until set; kept
  // across clear().
  void set_param_grad(ParamGrad mode) { param_grad_ = mode; }
  ParamGrad param_grad() const { return param_grad_; }

  // For op implementations: appends a node with an uninitialised output of `shape`.
  // The node needs a gradient if grad mode is on and any input needs one; otherwise `backward`
  // is dropped and nothing is saved for it.
  Var record(const char* op, const Shape& shape, std::initializer_list<Var> inputs, BackwardFn backward);
  Var record(const char* op, const Shape& shape, std::span<const Var> inputs, BackwardFn backward);

  template <class A>
  A& attrs(Var v) {
    static_assert(std::is_trivially_copyable_v<A> && sizeof(A) <= Node::kAttrBytes, "attrs too large or not POD");
    return *reinterpret_cast<A*>(nodes_[static_cast<size_t>(v.id)].attrs);
  }
  template <class A>
  static const A& attrs(const Node& n) {
    return *reinterpret_cast<const A*>(n.attrs);
  }

  // Scratch memory on the arena (uninitialised), alive until clear(): saved tensors, workspaces.
  real* alloc(int64_t n) { return arena_.allocate_array<real>(n); }
  template <class T>
  T* alloc_as(int64_t n) { return arena_.allocate_array<T>(n); }

  const Node& node(int32_t id) const { return nodes_[static_cast<size_t>(id)]; }
  int32_t input_id(const Node& n, int k) const { return input_ids_[static_cast<size_t>(n.in_begin + k)]; }
  const Node& input(const Node& n, int k) const { return node(input_id(n, k)); }
  // The gradient buffer of node `id`, zero-initialised on first use; nullptr when `id` needs none.
  real* grad_of(int32_t id);
  real* input_grad(const Node& n, int k) { return grad_of(input_id(n, k)); }
  // For a backward that can write every element of a gradient instead of adding to it (a GEMM
  // with beta 0): on the first use of the buffer `fresh` is set and the buffer is NOT zeroed, so
  // the caller must overwrite all of it; otherwise (other consumers already added to it) the
  // caller adds, as with grad_of. Saves the zero fill and the reads of zeros on large
  // activations' gradients.
  real* grad_for_overwrite(int32_t id, bool& fresh);

  // Reverse sweep from `out` with seed gradient 1 (out must have one element) or `seed`.
  void backward(Var out);
  void backward(Var out, const real* seed);

  // Drops every node and recycles the arena; parameters' gradients are untouched.
  void clear();
  size_t size() const { return nodes_.size(); }
  const Arena& arena() const { return arena_; }

  // Grad mode is per thread; see NoGradGuard.
  static bool grad_enabled();
  static void set_grad_enabled(bool on);

 private:
  Var push_leaf(const char* op, const Shape& shape, bool requires_grad);
  void backward_profiled(int32_t from);  // the sweep with per-part timing (a profile session is open)
  void zero_unreached_params();          // kOverwrite parameters no gradient reached: zeroed
  std::vector<Node> nodes_;
  std::vector<int32_t> overwrite_params_;  // ids of the kOverwrite parameter leaves
  ParamGrad param_grad_ = ParamGrad::kAccumulate;
  std::vector<int32_t> input_ids_;
  Arena arena_;
};

// Inside this scope ops record values but no backward (inference).
class NoGradGuard {
 public:
  NoGradGuard() : prev_(Tape::grad_enabled()) { Tape::set_grad_enabled(false); }
  ~NoGradGuard() { Tape::set_grad_enabled(prev_); }
  NoGradGuard(const NoGradGuard&) = delete;
  NoGradGuard& operator=(const NoGradGuard&) = delete;

 private:
  bool prev_;
};

inline const Node& Var::node() const {
  PONY_CHECK(valid(), "Var: use of an empty variable");
  return tape->node(id);
}

PONY_NS_END
