// vit_weights.cpp: reading ViT weights; see vit_weights.h.
#include "nn/vit_weights.h"

#include <cmath>
#include <set>
#include <sstream>

PONY_NS_BEGIN

namespace {

std::string shape_str(const std::vector<int64_t>& s) {
  std::ostringstream os;
  os << "[";
  for (size_t i = 0; i < s.size(); ++i) os << (i ? ", " : "") << s[i];
  os << "]";
  return os.str();
}

const SafeTensorEntry& need(const SafeTensors& st, const std::string& name, size_t rank) {
  const SafeTensorEntry* e = st.find(name);
  PONY_CHECK(e, "ViT weights ", st.source(), ": missing tensor '", name, "'");
  PONY_CHECK(e->shape.size() == rank, "ViT weights ", st.source(), ": tensor '", name, "' has shape ",
             shape_str(e->shape), ", expected ", rank, " dims");
  for (int64_t d : e->shape)
    PONY_CHECK(d >= 1, "ViT weights ", st.source(), ": tensor '", name, "' has shape ", shape_str(e->shape));
  return *e;
}

}  // namespace

ViTOptions vit_options_from(const SafeTensors& st) {
  ViTOptions o;
  const SafeTensorEntry& pw = need(st, "patch_embed.proj.weight", 4);
  PONY_CHECK(pw.shape[2] == pw.shape[3], "ViT weights ", st.source(), ": tensor 'patch_embed.proj.weight' has shape ",
             shape_str(pw.shape), ", expected a square kernel [dim, channels, p, p]");
  o.dim = pw.shape[0];
  o.in_channels = pw.shape[1];
  o.patch = pw.shape[2];
  const SafeTensorEntry& pos = need(st, "pos_embed", 3);
  const int64_t n = pos.shape[1] - 1;
  const auto g = static_cast<int64_t>(std::llround(std::sqrt(double(n))));
  PONY_CHECK(n >= 1 && g * g == n, "ViT weights ", st.source(), ": tensor 'pos_embed' has shape ", shape_str(pos.shape),
             ", expected [1, 1 + G*G, dim] (a square grid plus the CLS entry)");
  o.pos_grid = g;
  o.mlp_hidden = need(st, "blocks.0.mlp.fc1.weight", 2).shape[0];
  int64_t depth = 0;
  for (const SafeTensorEntry& e : st.entries()) {
    if (e.name.rfind("blocks.", 0) != 0) continue;
    const size_t dot = e.name.find('.', 7);
    const std::string idx = e.name.substr(7, dot == std::string::npos ? std::string::npos : dot - 7);
    PONY_CHECK(!idx.empty() && idx.size() <= 4 && idx.find_first_not_of("0123456789") == std::string::npos &&
                   (idx == "0" || idx[0] != '0'),
               "ViT weights ", st.source(), ": unknown tensor '", e.name, "' (expected blocks.<index>.*)");
    depth = std::max<int64_t>(depth, std::stoll(idx) + 1);
  }
  o.depth = depth;
  o.heads = o.dim % 64 == 0 ? o.dim / 64 : 0;
  auto it = st.metadata().find("num_heads");
  if (it != st.metadata().end()) {
    const std::string& v = it->second;
    PONY_CHECK(!v.empty() && v.size() <= 6 && v.find_first_not_of("0123456789") == std::string::npos, "ViT weights ",
               st.source(), ": metadata 'num_heads' = '", v, "', expected a positive integer");
    o.heads = std::stoll(v);
  }
  PONY_CHECK(o.heads >= 1 && o.dim % o.heads == 0, "ViT weights ", st.source(), ": dim ", o.dim,
             " needs metadata 'num_heads' (a divisor of dim) since it is not a multiple of 64");
  o.key_block = -1;
  return o;
}

void load_vit_weights(const SafeTensors& st, const ViT& vit, ParamStore& store) {
  PONY_CHECK(store.finalized(), "load_vit_weights: the parameter store must be finalized");
  const std::string& prefix = vit.prefix();
  const std::vector<Param*> params = store.under(prefix);
  const size_t skip = prefix.empty() ? 0 : prefix.size() + 1;
  std::set<std::string> expected;
  // Check everything first so that a bad file leaves the model untouched.
  for (const Param* p : params) {
    const std::string name = p->name().substr(skip);
    expected.insert(name);
    const SafeTensorEntry* e = st.find(name);
    PONY_CHECK(e, "ViT weights ", st.source(), ": missing tensor '", name, "' (expected shape ", p->shape().str(),
               ")");
    bool same = int(e->shape.size()) == p->shape().ndim;
    for (int d = 0; same && d < p->shape().ndim; ++d) same = e->shape[static_cast<size_t>(d)] == p->shape()[d];
    PONY_CHECK(same, "ViT weights ", st.source(), ": tensor '", name, "' has shape ", shape_str(e->shape),
               ", expected ", p->shape().str());
  }
  for (const SafeTensorEntry& e : st.entries())
    PONY_CHECK(expected.count(e.name), "ViT weights ", st.source(), ": unknown tensor '", e.name, "' (shape ",
               shape_str(e.shape), ")");
  for (Param* p : params) st.read_into(p->name().substr(skip), p->values());
}

std::unique_ptr<PretrainedViT> load_pretrained_vit(const std::string& path, const ViTOptions& base) {
  const SafeTensors st = SafeTensors::load(path);
  ViTOptions o = vit_options_from(st);
  o.resize = base.resize;
  o.map_to_pm1 = base.map_to_pm1;
  o.eps = base.eps;
  auto m = std::make_unique<PretrainedViT>();
  Rng rng(0);
  m->vit = ViT(m->store.scope(""), o, rng);
  m->store.finalize();
  load_vit_weights(st, m->vit, m->store);
  return m;
}

PONY_NS_END
