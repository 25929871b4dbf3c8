// optim.cpp: Adam/AdamW steps and global-norm clipping; see optim.h.
//
// Work is cut into fixed blocks of at most kBlock elements within each parameter, so the pool
// balances big and small parameters alike and reductions add block partials in a fixed order
// (same bits for any thread count).
#include "nn/optim.h"

#include <algorithm>
#include <cmath>

#include "autodiff/thread_pool.h"

PONY_NS_BEGIN

namespace {

constexpr int64_t kBlock = 1 << 14;

struct Block {
  int64_t begin, end;  // element range in the store's buffers
  int32_t param;       // index in registration order
};

template <class ParamRange>
std::vector<Block> blocks_of_unfrozen(ParamRange& params) {
  std::vector<Block> blocks;
  int32_t index = 0;
  for (auto& p : params) {
    if (!p.frozen()) {
      const int64_t b = p.offset(), e = p.offset() + p.numel();
      for (int64_t s = b; s < e; s += kBlock) blocks.push_back({s, std::min(e, s + kBlock), index});
    }
    ++index;
  }
  return blocks;
}

// parallel_for grain over blocks: small models run inline, without waking the pool.
int64_t block_grain(const std::vector<Block>& blocks) {
  int64_t total = 0;
  for (const Block& b : blocks) total += b.end - b.begin;
  return total < (int64_t(1) << 16) ? std::max<int64_t>(1, static_cast<int64_t>(blocks.size())) : 1;
}

void check_hyper(const AdamOptions& o) {
  PONY_CHECK(o.lr >= 0, "Adam: invalid learning rate ", o.lr);
  PONY_CHECK(o.eps >= 0, "Adam: invalid eps ", o.eps);
  PONY_CHECK(o.beta1 >= 0 && o.beta1 < 1, "Adam: invalid beta1 ", o.beta1, ", expected [0, 1)");
  PONY_CHECK(o.beta2 >= 0 && o.beta2 < 1, "Adam: invalid beta2 ", o.beta2, ", expected [0, 1)");
  PONY_CHECK(o.weight_decay >= 0, "Adam: invalid weight_decay ", o.weight_decay);
}

// The per-parameter scalars of one step, rounded to `real` as PyTorch rounds Python floats when
// they meet a float tensor.
struct StepScalars {
  real decay_factor;  // AdamW: 1 - lr * wd
  real l2;            // Adam: wd
  real step_size;     // lr / (1 - beta1^t)
  real bc2_sqrt;      // sqrt(1 - beta2^t)
};

// Sum of squares in double with kLanes independent accumulators (vectorisable, and a fixed
// order, so the same bits on every run).
double sum_squares(const real* x, int64_t n) {
  constexpr int kLanes = 8;
  double acc[kLanes] = {};
  int64_t i = 0;
  for (; i + kLanes <= n; i += kLanes)
    for (int j = 0; j < kLanes; ++j) {
      const double v = x[i + j];
      acc[j] += v * v;
    }
  for (; i < n; ++i) {
    const double v = x[i];
    acc[0] += v * v;
  }
  double total = 0;
  for (double a : acc) total += a;
  return total;
}

struct AdamConsts {
  real w1;  // lerp weight 1 - beta1
  real b2, one_minus_b2, eps;
};

enum class Decay { None, L2, Decoupled };

// One parameter's slice, in PyTorch's order of operations. Branch-free so that it vectorises
// (optim.cpp is built with -fno-math-errno; sqrt and division stay correctly rounded).
template <Decay D>
void adam_update(real* __restrict p, const real* __restrict g, real* __restrict m, real* __restrict v, int64_t n,
                 const StepScalars& s, const AdamConsts& c) {
  const real w1 = c.w1, b2 = c.b2, omb2 = c.one_minus_b2, eps = c.eps;
  const real neg_step = -s.step_size, bc2_sqrt = s.bc2_sqrt, decay = s.decay_factor, l2 = s.l2;
  // torch.lerp(m, g, w) is m + w (g - m) for |w| < 0.5 and g - (g - m)(1 - w) otherwise.
  const bool small = std::abs(w1) < real(0.5);
  const real wa = small ? w1 : real(1) - w1;
  if (small) {
    for (int64_t i = 0; i < n; ++i) {
      real pi = p[i], gi = g[i];
      if constexpr (D == Decay::Decoupled) pi *= decay;
      if constexpr (D == Decay::L2) gi = gi + l2 * pi;
      const real mi = m[i] + wa * (gi - m[i]);
      const real vi = v[i] * b2 + omb2 * gi * gi;
      m[i] = mi;
      v[i] = vi;
      p[i] = pi + neg_step * mi / (std::sqrt(vi) / bc2_sqrt + eps);
    }
  } else {
    for (int64_t i = 0; i < n; ++i) {
      real pi = p[i], gi = g[i];
      if constexpr (D == Decay::Decoupled) pi *= decay;
      if constexpr (D == Decay::L2) gi = gi + l2 * pi;
      const real mi = gi - (gi - m[i]) * wa;
      const real vi = v[i] * b2 + omb2 * gi * gi;
      m[i] = mi;
      v[i] = vi;
      p[i] = pi + neg_step * mi / (std::sqrt(vi) / bc2_sqrt + eps);
    }
  }
}

double norm_blocks(std::span<const real> g, const std::vector<Block>& blocks, double norm_type) {
  std::vector<double> partial(blocks.size(), 0.0);
  const bool inf = std::isinf(norm_type);
  const bool two = norm_type == 2.0;
  const int64_t nblocks = static_cast<int64_t>(blocks.size());
  ThreadPool::global().parallel_for(0, nblocks, block_grain(blocks), [&](int64_t bb, int64_t be) {
    for (int64_t k = bb; k < be; ++k) {
      const Block& b = blocks[static_cast<size_t>(k)];
      double acc = 0;
      if (inf) {
        for (int64_t i = b.begin; i < b.end; ++i) {
          const double a = std::abs(static_cast<double>(g[static_cast<size_t>(i)]));
          // NaN must win, as in torch's max.
          if (a > acc || std::isnan(a)) acc = a;
        }
      } else if (two) {
        acc = sum_squares(g.data() + b.begin, b.end - b.begin);
      } else {
        for (int64_t i = b.begin; i < b.end; ++i)
          acc += std::pow(std::abs(static_cast<double>(g[static_cast<size_t>(i)])), norm_type);
      }
      partial[static_cast<size_t>(k)] = acc;
    }
  });
  double total = 0;
  if (inf) {
    for (double a : partial)
      if (a > total || std::isnan(a)) total = a;
    return total;
  }
  for (double a : partial) total += a;
  return two ? std::sqrt(total) : std::pow(total, 1.0 / norm_type);
}

}  // namespace

Adam::Adam(ParamStore& store, const AdamOptions& options, std::vector<ParamGroup> groups)
    : Adam(store, options, std::move(groups), false) {}

static AdamOptions to_adam_options(const AdamWOptions& o) {
  return AdamOptions{o.lr, o.beta1, o.beta2, o.eps, o.weight_decay};
}

AdamW::AdamW(ParamStore& store, const AdamWOptions& options, std::vector<ParamGroup> groups)
    : Adam(store, to_adam_options(options), std::move(groups), true) {}

Adam::Adam(ParamStore& store, const AdamOptions& options, std::vector<ParamGroup> groups, bool decoupled)
    : store_(&store), decoupled_(decoupled), beta1_(options.beta1), beta2_(options.beta2), eps_(options.eps) {
  const char* name = decoupled ? "AdamW" : "Adam";
  check_hyper(options);
  PONY_CHECK(store.finalized(), name, ": the ParamStore must be finalized before making the optimizer");
  groups_.push_back({"", options.lr, options.weight_decay});
  for (const ParamGroup& g : groups) {
    PONY_CHECK(!g.prefix.empty(), name, ": a parameter group needs a non-empty prefix (the default group is \"\")");
    PONY_CHECK(g.lr >= 0, name, ": group '", g.prefix, "': invalid learning rate ", g.lr);
    const double wd = g.weight_decay.value_or(options.weight_decay);
    PONY_CHECK(wd >= 0, name, ": group '", g.prefix, "': invalid weight_decay ", wd);
    for (const Group& h : groups_)
      PONY_CHECK(h.prefix != g.prefix, name, ": two parameter groups with prefix '", g.prefix, "'");
    PONY_CHECK(!store.under(g.prefix).empty(), name, ": parameter group '", g.prefix, "' matches no parameter");
    groups_.push_back({g.prefix, g.lr, wd});
  }
  for (Param& p : store) {
    int32_t best = 0;
    size_t best_len = 0;
    for (size_t k = 1; k < groups_.size(); ++k) {
      const std::string& pre = groups_[k].prefix;
      if (pre.size() > best_len && ParamStore::name_has_prefix(p.name(), pre)) {
        best = static_cast<int32_t>(k);
        best_len = pre.size();
      }
    }
    index_.emplace(p.name(), params_.size());
    params_.push_back(&p);
    group_index_.push_back(best);
  }
  steps_.assign(params_.size(), 0);
  exp_avg_.assign(store.values().size(), real(0));
  exp_avg_sq_.assign(store.values().size(), real(0));
}

Adam::Group& Adam::group(std::string_view prefix) {
  for (Group& g : groups_)
    if (g.prefix == prefix) return g;
  throw_error(kind(), ": no parameter group with prefix '", prefix, "'");
}

const Adam::Group& Adam::group_of(const Param& p) const {
  return groups_[static_cast<size_t>(group_index_[index_of(p.name(), "group_of")])];
}

size_t Adam::index_of(std::string_view name, const char* what) const {
  auto it = index_.find(std::string(name));
  PONY_CHECK(it != index_.end(), kind(), "::", what, ": no parameter named '", name, "'");
  return it->second;
}

int64_t Adam::step_count(std::string_view name) const { return steps_[index_of(name, "step_count")]; }

std::span<const real> Adam::exp_avg(std::string_view name) const {
  const Param* p = params_[index_of(name, "exp_avg")];
  return {exp_avg_.data() + p->offset(), static_cast<size_t>(p->numel())};
}

std::span<const real> Adam::exp_avg_sq(std::string_view name) const {
  const Param* p = params_[index_of(name, "exp_avg_sq")];
  return {exp_avg_sq_.data() + p->offset(), static_cast<size_t>(p->numel())};
}

void Adam::set_state(std::string_view name, int64_t step, std::span<const real> m, std::span<const real> v) {
  const size_t k = index_of(name, "set_state");
  const Param* p = params_[k];
  PONY_CHECK(step >= 0, kind(), "::set_state: '", name, "': negative step ", step);
  PONY_CHECK(static_cast<int64_t>(m.size()) == p->numel() && static_cast<int64_t>(v.size()) == p->numel(),
             kind(), "::set_state: '", name, "' has ", p->numel(), " elements, got exp_avg ", m.size(),
             " and exp_avg_sq ", v.size());
  steps_[k] = step;
  std::copy(m.begin(), m.end(), exp_avg_.begin() + p->offset());
  std::copy(v.begin(), v.end(), exp_avg_sq_.begin() + p->offset());
}

void Adam::step() {
  for (const Group& g : groups_) {
    PONY_CHECK(g.lr >= 0 && g.weight_decay >= 0, kind(), ": group '", g.prefix, "' has lr ", g.lr,
               " and weight_decay ", g.weight_decay, ", expected both >= 0");
  }
  std::vector<StepScalars> sc(params_.size());
  for (size_t k = 0; k < params_.size(); ++k) {
    if (params_[k]->frozen()) continue;
    const int64_t t = ++steps_[k];
    const Group& g = groups_[static_cast<size_t>(group_index_[k])];
    const double bc1 = 1.0 - std::pow(beta1_, static_cast<double>(t));
    const double bc2 = 1.0 - std::pow(beta2_, static_cast<double>(t));
    sc[k] = {static_cast<real>(1.0 - g.lr * g.weight_decay), static_cast<real>(g.weight_decay),
             static_cast<real>(g.lr / bc1), static_cast<real>(std::sqrt(bc2))};
  }
  const std::vector<Block> blocks = blocks_of_unfrozen(*store_);
  real* pv = store_->values().data();
  const real* pg = store_->grads().data();
  real* m = exp_avg_.data();
  real* v = exp_avg_sq_.data();
  const bool decoupled = decoupled_;
  const AdamConsts c{static_cast<real>(1.0 - beta1_), static_cast<real>(beta2_), static_cast<real>(1.0 - beta2_),
                     static_cast<real>(eps_)};
  const int64_t nblocks = static_cast<int64_t>(blocks.size());
  ThreadPool::global().parallel_for(0, nblocks, block_grain(blocks), [&](int64_t bb, int64_t be) {
    for (int64_t k = bb; k < be; ++k) {
      const Block& b = blocks[static_cast<size_t>(k)];
      const StepScalars& s = sc[static_cast<size_t>(b.param)];
      const int64_t i0 = b.begin, n = b.end - b.begin;
      if (decoupled)
        adam_update<Decay::Decoupled>(pv + i0, pg + i0, m + i0, v + i0, n, s, c);
      else if (s.l2 != 0)
        adam_update<Decay::L2>(pv + i0, pg + i0, m + i0, v + i0, n, s, c);
      else
        adam_update<Decay::None>(pv + i0, pg + i0, m + i0, v + i0, n, s, c);
    }
  });
}

double grad_norm(const ParamStore& store, double norm_type) {
  PONY_CHECK(norm_type > 0, "grad_norm: norm_type ", norm_type, " must be > 0 (or INFINITY)");
  const std::vector<Block> blocks = blocks_of_unfrozen(store);
  return norm_blocks(store.grads(), blocks, norm_type);
}

double clip_grad_norm(ParamStore& store, double max_norm, double norm_type) {
  PONY_CHECK(norm_type > 0, "clip_grad_norm: norm_type ", norm_type, " must be > 0 (or INFINITY)");
  const std::vector<Block> blocks = blocks_of_unfrozen(store);
  const double total = norm_blocks(store.grads(), blocks, norm_type);
  // std::min(NaN, 1.0) is NaN, as torch.clamp propagates it.
  const real c = static_cast<real>(std::min(max_norm / (total + 1e-6), 1.0));
  if (c == real(1)) return total;  // multiplying by one changes nothing
  real* g = store.grads().data();
  const int64_t nblocks = static_cast<int64_t>(blocks.size());
  ThreadPool::global().parallel_for(0, nblocks, block_grain(blocks), [&](int64_t bb, int64_t be) {
    for (int64_t k = bb; k < be; ++k) {
      const Block& b = blocks[static_cast<size_t>(k)];
      for (int64_t i = b.begin; i < b.end; ++i) g[i] *= c;
    }
  });
  return total;
}

PONY_NS_END
