// mlp.cpp: MLP and CoordMLP; see mlp.h. Hidden layers are fused linear+ReLU nodes.
// A Dropout after a middle linear commutes with the following ReLU (the mask scale is positive),
// so it is applied after the fused node with the same result as PyTorch's order.
#include "nn/mlp.h"

#include <string>

#include "autodiff/ops.h"

PONY_NS_BEGIN

MLP::MLP(ParamScope scope, const MLPOptions& o, Rng& rng) : o_(o) {
  PONY_CHECK(o.num_layers >= 1 && o.in >= 1 && o.out >= 1 && o.hidden >= 1, "MLP '", scope.prefix(), "': ",
             o.num_layers, " layers ", o.in, " -> ", o.hidden, " -> ", o.out, " (all must be positive)");
  ParamScope net = scope.scope("network");
  int idx = 0;  // position in the reference's nn.Sequential
  for (int l = 0; l < o.num_layers; ++l) {
    const int64_t in = l == 0 ? o.in : o.hidden;
    const int64_t out = l == o.num_layers - 1 ? o.out : o.hidden;
    if (l > 0) ++idx;  // the ReLU before this linear
    layers_.emplace_back(net.scope(std::to_string(idx)), in, out, false, rng);
    ++idx;
    if (l > 0 && l < o.num_layers - 1 && o.dropout > 0) ++idx;  // its Dropout
  }
}

Var MLP::forward(const ParamVars& pv, Var x, Rng* rng) const {
  Var h = x;
  const int L = static_cast<int>(layers_.size());
  for (int l = 0; l < L; ++l) {
    const bool last = l == L - 1;
    h = layers_[static_cast<size_t>(l)].forward(pv, h, last ? o_.out_act : Activation::kRelu);
    if (!last && l > 0) h = dropout(h, o_.dropout, rng);
  }
  return h;
}

Dual MLP::forward(const ParamVars& pv, const Dual& x) const {
  PONY_CHECK(o_.out_act == Activation::kNone || o_.out_act == Activation::kRelu, "MLP: the Dual forward supports ",
             "output activations none and relu, not ", activation_name(o_.out_act));
  Dual h = x;
  const int L = static_cast<int>(layers_.size());
  for (int l = 0; l < L; ++l) {
    h = layers_[static_cast<size_t>(l)].forward(pv, h);
    if (l < L - 1 || o_.out_act == Activation::kRelu) h = dual_relu(h);
  }
  return h;
}

CoordMLP::CoordMLP(ParamScope scope, const CoordMLPOptions& o, Rng& rng) : o_(o) {
  PONY_CHECK(o.in >= 1 && o.harmonics >= 0 && o.feat_dim >= 0, "CoordMLP '", scope.prefix(), "': in ", o.in,
             ", harmonics ", o.harmonics, ", feat_dim ", o.feat_dim);
  PONY_CHECK(o.harmonics > 0 || o.concat_input, "CoordMLP '", scope.prefix(),
             "': no harmonics and no raw input leaves nothing to embed");
  const int64_t emb = o.harmonics > 0 ? embedding().out_dim(o.in) : o.in;
  in_layer_ = Linear(scope.scope("in_layer"), emb, o.hidden, true, rng);
  mlp_ = MLP(scope.scope("mlp"), {o.hidden + o.feat_dim, o.out, o.num_layers, o.hidden, o.dropout, o.out_act}, rng);
}

Var CoordMLP::forward(const ParamVars& pv, Var x, Var feat, Rng* rng) const {
  PONY_CHECK(x.valid() && x.ndim() >= 1 && x.shape()[-1] == o_.in, "CoordMLP: x ",
             x.valid() ? x.shape().str() : std::string("(empty)"), ", expected [..., ", o_.in, "]");
  PONY_CHECK(feat.valid() == (o_.feat_dim > 0), "CoordMLP: built with feat_dim ", o_.feat_dim, " but called ",
             feat.valid() ? "with" : "without", " a feature");
  Var p = o_.symmetrize ? mirror(x, 0) : x;
  Var e = o_.harmonics > 0 ? embedding().forward(p) : p;
  Var h = in_layer_.forward(pv, e, Activation::kRelu);
  if (feat.valid()) {
    const Shape hs = h.shape();
    PONY_CHECK(feat.ndim() >= 1 && feat.ndim() <= hs.ndim && feat.shape()[-1] == o_.feat_dim && feat.shape()[0] == hs[0],
               "CoordMLP: feat ", feat.shape().str(), " vs x ", x.shape().str(), ", expected [", hs[0], ", ...",
               o_.feat_dim, "]");
    Var f = relu(feat);
    while (f.ndim() < hs.ndim) f = unsqueeze(f, 1);
    Shape fs = hs;
    fs.dims[fs.ndim - 1] = static_cast<int32_t>(o_.feat_dim);
    if (f.shape() != fs) f = expand(f, fs);
    h = concat({h, f}, -1);
  }
  return mlp_.forward(pv, h, rng);
}

Dual CoordMLP::forward(const ParamVars& pv, const Dual& x, Var feat) const {
  PONY_CHECK(x.value.valid() && x.value.ndim() == 2 && x.value.shape()[1] == o_.in, "CoordMLP: dual points must be [N, ",
             o_.in, "]");
  PONY_CHECK(feat.valid() == (o_.feat_dim > 0), "CoordMLP: built with feat_dim ", o_.feat_dim, " but called ",
             feat.valid() ? "with" : "without", " a feature");
  Dual p = o_.symmetrize ? mirror(x, 0) : x;
  Dual e = o_.harmonics > 0 ? embedding().forward(p) : p;
  Dual h = dual_relu(in_layer_.forward(pv, e));
  if (feat.valid()) {
    const int64_t N = x.value.shape()[0], K = x.tangent.shape()[1];
    PONY_CHECK(feat.ndim() == 2 && feat.shape()[0] == N && feat.shape()[1] == o_.feat_dim, "CoordMLP: dual feat ",
               feat.shape().str(), ", expected [", N, ", ", o_.feat_dim, "]");
    const real zero = 0;
    Var tz = expand(x.value.tape->constant(Shape{1, 1, 1}, &zero), Shape{N, K, o_.feat_dim});
    h = dual_concat({h, Dual{relu(feat), tz}});
  }
  return mlp_.forward(pv, h);
}

PONY_NS_END
