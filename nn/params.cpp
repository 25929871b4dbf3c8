// params.cpp: ParamStore, ParamScope and the initialisers; see params.h.
#include "nn/params.h"

#include <algorithm>
#include <cstring>

PONY_NS_BEGIN

namespace {

// Each parameter starts on a 64-byte boundary (one cache line / AVX-512 vector).
constexpr int64_t kAlignElems = 64 / static_cast<int64_t>(sizeof(real));

int64_t align_up(int64_t n) { return (n + kAlignElems - 1) / kAlignElems * kAlignElems; }

// Dot-separated components of printable, non-space ASCII; no empty component. Names starting with
// "__" are reserved (safetensors uses "__metadata__").
void check_name(std::string_view name) {
  PONY_CHECK(!name.empty(), "ParamStore: empty parameter name");
  PONY_CHECK(name.substr(0, 2) != "__", "ParamStore: parameter name '", name, "' starts with the reserved '__'");
  bool component_empty = true;
  for (char c : name) {
    if (c == '.') {
      PONY_CHECK(!component_empty, "ParamStore: parameter name '", name, "' has an empty component");
      component_empty = true;
      continue;
    }
    PONY_CHECK(c > ' ' && c < 127, "ParamStore: parameter name '", name,
               "' contains a character that is not printable non-space ASCII");
    component_empty = false;
  }
  PONY_CHECK(!component_empty, "ParamStore: parameter name '", name, "' has an empty component");
}

std::string join(std::string_view prefix, std::string_view name) {
  if (prefix.empty()) return std::string(name);
  std::string s;
  s.reserve(prefix.size() + 1 + name.size());
  s.append(prefix).append(".").append(name);
  return s;
}

}  // namespace

namespace init {
ParamInit zeros() {
  return [](std::span<real> v) { std::fill(v.begin(), v.end(), real(0)); };
}
ParamInit constant(real c) {
  return [c](std::span<real> v) { std::fill(v.begin(), v.end(), c); };
}
ParamInit normal(Rng& rng, real stddev) {
  return [&rng, stddev](std::span<real> v) {
    for (real& x : v) x = static_cast<real>(rng.normal()) * stddev;
  };
}
ParamInit uniform(Rng& rng, real lo, real hi) {
  return [&rng, lo, hi](std::span<real> v) {
    for (real& x : v) x = static_cast<real>(rng.uniform(lo, hi));
  };
}
}  // namespace init

// ---- Param ----

real* Param::value() {
  store_->check_finalized("Param::value");
  return store_->values_.data() + offset_;
}
const real* Param::value() const {
  store_->check_finalized("Param::value");
  return store_->values_.data() + offset_;
}
real* Param::grad() {
  store_->check_finalized("Param::grad");
  return store_->grads_.data() + offset_;
}
const real* Param::grad() const {
  store_->check_finalized("Param::grad");
  return store_->grads_.data() + offset_;
}

Tensor Param::value_tensor() const { return Tensor(shape_, values()); }
Tensor Param::grad_tensor() const { return Tensor(shape_, grads()); }

void Param::assign(const Tensor& t) {
  PONY_CHECK(t.shape() == shape_, "Param::assign: '", name_, "' has shape ", shape_.str(), ", got ",
             t.shape().str());
  std::copy(t.values().begin(), t.values().end(), values().begin());
}

// ---- ParamScope ----

ParamScope::ParamScope(ParamStore& store, std::string prefix) : store_(&store), prefix_(std::move(prefix)) {
  if (!prefix_.empty()) check_name(prefix_);
}
ParamScope ParamScope::scope(std::string_view name) const { return ParamScope(*store_, join(prefix_, name)); }
std::string ParamScope::full_name(std::string_view leaf) const { return join(prefix_, leaf); }
Param& ParamScope::add(std::string_view name, const Shape& shape, const ParamInit& init) {
  return store_->add(join(prefix_, name), shape, init);
}
Param& ParamScope::add(std::string_view name, const Tensor& init) { return store_->add(join(prefix_, name), init); }
Param& ParamScope::get(std::string_view name) const { return store_->get(join(prefix_, name)); }

// ---- ParamStore ----

Param& ParamStore::add(std::string_view name, const Shape& shape, const ParamInit& init) {
  PONY_CHECK(!finalized_, "ParamStore::add: '", name, "' added after finalize(); add every parameter first");
  check_name(name);
  std::string key(name);
  PONY_CHECK(!by_name_.count(key), "ParamStore::add: duplicate parameter name '", name, "'");
  const int64_t offset = align_up(static_cast<int64_t>(values_.size()));
  const int64_t n = shape.numel();
  values_.resize(static_cast<size_t>(align_up(offset + n)), real(0));
  if (init) init(std::span<real>(values_.data() + offset, static_cast<size_t>(n)));
  Param& p = params_.emplace_back();
  p.store_ = this;
  p.name_ = std::move(key);
  p.shape_ = shape;
  p.offset_ = offset;
  by_name_.emplace(p.name_, &p);
  return p;
}

Param& ParamStore::add(std::string_view name, const Tensor& init) {
  const real* src = init.data();
  return add(name, init.shape(), [src](std::span<real> v) { std::copy(src, src + v.size(), v.begin()); });
}

void ParamStore::finalize() {
  if (finalized_) return;
  grads_.assign(values_.size(), real(0));
  finalized_ = true;
}

void ParamStore::check_finalized(const char* what) const {
  PONY_CHECK(finalized_, what, ": the ParamStore is not finalized; call finalize() after adding every parameter");
}

Param* ParamStore::find(std::string_view name) {
  auto it = by_name_.find(std::string(name));
  return it == by_name_.end() ? nullptr : it->second;
}
const Param* ParamStore::find(std::string_view name) const {
  auto it = by_name_.find(std::string(name));
  return it == by_name_.end() ? nullptr : it->second;
}
Param& ParamStore::get(std::string_view name) {
  Param* p = find(name);
  PONY_CHECK(p, "ParamStore: no parameter named '", name, "' (", params_.size(), " registered)");
  return *p;
}
const Param& ParamStore::get(std::string_view name) const {
  const Param* p = find(name);
  PONY_CHECK(p, "ParamStore: no parameter named '", name, "' (", params_.size(), " registered)");
  return *p;
}

bool ParamStore::name_has_prefix(std::string_view name, std::string_view prefix) {
  if (prefix.empty()) return true;
  if (name.size() < prefix.size() || name.substr(0, prefix.size()) != prefix) return false;
  return name.size() == prefix.size() || name[prefix.size()] == '.';
}

std::vector<Param*> ParamStore::under(std::string_view prefix) {
  std::vector<Param*> out;
  for (Param& p : params_)
    if (name_has_prefix(p.name_, prefix)) out.push_back(&p);
  return out;
}

int ParamStore::freeze(std::string_view prefix) {
  int count = 0;
  for (Param& p : params_) {
    if (!name_has_prefix(p.name_, prefix)) continue;
    p.frozen_ = true;
    if (finalized_) std::fill_n(grads_.data() + p.offset_, p.numel(), real(0));
    ++count;
  }
  PONY_CHECK(count > 0, "ParamStore::freeze: no parameter under '", prefix, "'");
  return count;
}

int ParamStore::unfreeze(std::string_view prefix) {
  int count = 0;
  for (Param& p : params_) {
    if (!name_has_prefix(p.name_, prefix)) continue;
    p.frozen_ = false;
    ++count;
  }
  PONY_CHECK(count > 0, "ParamStore::unfreeze: no parameter under '", prefix, "'");
  return count;
}

void ParamStore::zero_grad() {
  check_finalized("ParamStore::zero_grad");
  // An empty store has no buffer: memset(nullptr, 0, 0) is undefined (UBSan reports it).
  if (!grads_.empty()) std::memset(static_cast<void*>(grads_.data()), 0, grads_.size() * sizeof(real));
}

std::span<real> ParamStore::values() {
  check_finalized("ParamStore::values");
  return values_;
}
std::span<const real> ParamStore::values() const {
  check_finalized("ParamStore::values");
  return values_;
}
std::span<real> ParamStore::grads() {
  check_finalized("ParamStore::grads");
  return grads_;
}
std::span<const real> ParamStore::grads() const {
  check_finalized("ParamStore::grads");
  return grads_;
}

int64_t ParamStore::numel() const {
  int64_t n = 0;
  for (const Param& p : params_) n += p.numel();
  return n;
}

Var ParamStore::bind(Tape& tape, Param& p) {
  PONY_CHECK(p.store_ == this, "ParamStore::bind: '", p.name_, "' belongs to another store");
  check_finalized("ParamStore::bind");
  return tape.param(p.shape_, values_.data() + p.offset_, p.frozen_ ? nullptr : grads_.data() + p.offset_);
}

PONY_NS_END
