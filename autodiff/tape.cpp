// tape.cpp: recording and the reverse sweep; see tape.h.
#include "autodiff/tape.h"

#include "autodiff/profile.h"
#include "autodiff/thread_pool.h"

#include <algorithm>
#include <cstring>

PONY_NS_BEGIN

namespace {
thread_local bool g_grad_enabled = true;
}

bool Tape::grad_enabled() { return g_grad_enabled; }
void Tape::set_grad_enabled(bool on) { g_grad_enabled = on; }

real Var::item() const {
  PONY_CHECK(numel() == 1, "Var::item: ", node().op, " has shape ", shape().str(), ", expected one element");
  return data()[0];
}

Tensor Var::value() const { return Tensor(shape(), std::span<const real>(data(), static_cast<size_t>(numel()))); }

Tensor Var::grad_tensor() const {
  if (!grad()) return Tensor(shape());
  return Tensor(shape(), std::span<const real>(grad(), static_cast<size_t>(numel())));
}

Tape::Tape(size_t arena_chunk_bytes) : arena_(arena_chunk_bytes) {
  nodes_.reserve(1024);
  input_ids_.reserve(2048);
}

Var Tape::push_leaf(const char* op, const Shape& shape, bool requires_grad) {
  Node n;
  n.shape = shape;
  n.op = op;
  n.value = alloc(shape.numel());
  n.requires_grad = requires_grad;
  n.in_begin = static_cast<int32_t>(input_ids_.size());
  nodes_.push_back(n);
  return Var{this, static_cast<int32_t>(nodes_.size() - 1)};
}

Var Tape::constant(const Shape& shape, const real* data) {
  Var v = push_leaf("constant", shape, false);
  std::memcpy(v.data(), data, sizeof(real) * static_cast<size_t>(shape.numel()));
  return v;
}

Var Tape::constant(const Tensor& t) { return constant(t.shape(), t.data()); }

Var Tape::scalar(real x) { return constant(Shape{}, &x); }

Var Tape::input(const Tensor& t, bool requires_grad) {
  Var v = push_leaf("input", t.shape(), requires_grad && grad_enabled());
  std::memcpy(v.data(), t.data(), sizeof(real) * static_cast<size_t>(t.numel()));
  return v;
}

namespace {
// Where a kOverwrite parameter's buffer waits (in the leaf's attrs) until a gradient reaches it.
struct PendingParamGrad {
  real* buffer;
};
}  // namespace

Var Tape::param(const Shape& shape, const real* value, real* grad, ParamGrad mode) {
  const bool overwrite = mode == ParamGrad::kOverwrite && grad_enabled() && grad != nullptr;
  if (overwrite)
    for (int32_t id : overwrite_params_) {
      const Node& m = nodes_[static_cast<size_t>(id)];
      if (attrs<PendingParamGrad>(m).buffer != grad) continue;
      PONY_CHECK(m.value == value && m.numel() == shape.numel(), "Tape::param: gradient buffer bound twice, to ",
                 m.shape.str(), " and ", shape.str(), " values at different addresses");
      return Var{this, id};
    }
  Node n;
  n.shape = shape;
  n.op = "param";
  // The value is read in place: ops never write their inputs.
  n.value = const_cast<real*>(value);
  n.requires_grad = grad_enabled() && grad != nullptr;
  // kOverwrite: no buffer until the first gradient (grad_for_overwrite hands it out as fresh).
  n.grad = n.requires_grad && !overwrite ? grad : nullptr;
  n.external_grad = n.requires_grad;
  n.in_begin = static_cast<int32_t>(input_ids_.size());
  if (overwrite) *reinterpret_cast<PendingParamGrad*>(n.attrs) = {grad};
  nodes_.push_back(n);
  const int32_t id = static_cast<int32_t>(nodes_.size() - 1);
  if (overwrite) overwrite_params_.push_back(id);
  return Var{this, id};
}

Var Tape::param(const Tensor& value, Tensor& grad, ParamGrad mode) {
  PONY_CHECK(value.numel() == grad.numel(), "Tape::param: value ", value.shape().str(), " and grad ",
             grad.shape().str(), " differ in size");
  return param(value.shape(), value.data(), grad.data(), mode);
}

void Tape::zero_unreached_params() {
  for (int32_t id : overwrite_params_) {
    Node& n = nodes_[static_cast<size_t>(id)];
    if (n.grad) continue;
    n.grad = attrs<PendingParamGrad>(n).buffer;
    std::memset(n.grad, 0, sizeof(real) * static_cast<size_t>(n.numel()));
  }
}

Var Tape::record(const char* op, const Shape& shape, std::initializer_list<Var> inputs, BackwardFn backward) {
  return record(op, shape, std::span<const Var>(inputs.begin(), inputs.size()), backward);
}

Var Tape::record(const char* op, const Shape& shape, std::span<const Var> inputs, BackwardFn backward) {
  Node n;
  n.shape = shape;
  n.op = op;
  n.in_begin = static_cast<int32_t>(input_ids_.size());
  n.in_count = static_cast<int32_t>(inputs.size());
  bool needs = false;
  for (const Var& in : inputs) {
    PONY_CHECK(in.tape == this, op, ": input from another tape (or an empty Var)");
    input_ids_.push_back(in.id);
    needs = needs || nodes_[static_cast<size_t>(in.id)].requires_grad;
  }
  n.requires_grad = needs && grad_enabled() && backward != nullptr;
  n.backward = n.requires_grad ? backward : nullptr;
  n.value = alloc(shape.numel());
  n.part = static_cast<uint8_t>(profile::current_part());
  nodes_.push_back(n);
  return Var{this, static_cast<int32_t>(nodes_.size() - 1)};
}

real* Tape::grad_for_overwrite(int32_t id, bool& fresh) {
  Node& n = nodes_[static_cast<size_t>(id)];
  fresh = false;
  if (!n.requires_grad) return nullptr;
  if (!n.grad) {
    n.grad = n.external_grad ? attrs<PendingParamGrad>(n).buffer : alloc(n.numel());
    fresh = true;
  }
  return n.grad;
}

namespace {

// Images' gradients run to megabytes: one thread's memset of them left the other cores idle.
// Out of line, so that grad_of's common path (small or already allocated) stays short.
[[gnu::noinline]] void zero_fill_on_pool(real* g, int64_t n) {
  ThreadPool::global().parallel_for(0, n, int64_t(1) << 16, [g](int64_t b, int64_t e) {
    std::memset(g + b, 0, sizeof(real) * static_cast<size_t>(e - b));
  });
}

}  // namespace

real* Tape::grad_of(int32_t id) {
  bool fresh = false;
  real* g = grad_for_overwrite(id, fresh);
  if (!fresh) return g;
  const int64_t n = node(id).numel();
  if (n < (int64_t(1) << 17)) [[likely]]
    std::memset(g, 0, sizeof(real) * static_cast<size_t>(n));
  else
    zero_fill_on_pool(g, n);
  return g;
}

void Tape::backward(Var out) {
  PONY_CHECK(out.numel() == 1, "Tape::backward: output ", out.node().op, " has shape ", out.shape().str(),
             "; pass a seed gradient for non-scalar outputs");
  real one = 1;
  backward(out, &one);
}

void Tape::backward(Var out, const real* seed) {
  PONY_CHECK(out.tape == this, "Tape::backward: variable from another tape");
  real* g = grad_of(out.id);
  if (g) {  // else nothing on the way to `out` needs a gradient
    const int64_t n = out.numel();
    for (int64_t i = 0; i < n; ++i) g[i] += seed[i];
    if (profile::active_session()) [[unlikely]] {
      backward_profiled(out.id);
    } else {
      // Reverse topological order is reverse recording order: a plain loop, no recursion.
      for (int32_t i = out.id; i >= 0; --i) {
        const Node& nd = nodes_[static_cast<size_t>(i)];
        if (nd.backward && nd.grad) nd.backward(*this, nd);
      }
    }
  }
  zero_unreached_params();
}

// The same sweep, charging each record's backward to the part it was recorded under. The clock is
// read only where the part changes between consecutive records, so long runs of one part cost
// one mark.
void Tape::backward_profiled(int32_t from) {
  profile::ProfileSession& session = *profile::active_session();
  // Restores the forward bins and the caller's part even when a backward function throws.
  struct Sweep {
    profile::ProfileSession& s;
    profile::Part caller = profile::current_part();
    explicit Sweep(profile::ProfileSession& session) : s(session) {
      s.charge();
      s.set_backward(true);
    }
    ~Sweep() {
      s.charge();
      s.set_backward(false);
      profile::detail::g_part = caller;
    }
  } sweep(session);
  for (int32_t i = from; i >= 0; --i) {
    const Node& nd = nodes_[static_cast<size_t>(i)];
    if (!(nd.backward && nd.grad)) continue;
    const auto part = static_cast<profile::Part>(nd.part);
    if (part != profile::current_part()) {
      session.charge();
      profile::detail::g_part = part;
    }
    nd.backward(*this, nd);
  }
}

void Tape::clear() {
  nodes_.clear();
  overwrite_params_.clear();
  input_ids_.clear();
  arena_.reset();
}

PONY_NS_END
