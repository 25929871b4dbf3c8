// encoder.cpp: the conv / DINO-token image encoder; see encoder.h.
#include "core/model/encoder.h"

#include <string>

#include "autodiff/ops.h"
#include "core/model/viewpoint.h"

PONY_NS_BEGIN

namespace {
int log2_exact(int64_t x) {
  int k = 0;
  while ((int64_t(1) << k) < x) ++k;
  return (int64_t(1) << k) == x ? k : -1;
}
// GroupNorm groups: 4 channels per group as Encoder32, else one group.
int groups_for(int64_t channels) { return channels % 4 == 0 ? int(channels / 4) : 1; }
}  // namespace

std::string resolve_encoder_kind(const std::string& kind, bool dino_tokens) {
  if (kind == "auto") return dino_tokens ? "dino" : "conv";
  PONY_CHECK(kind == "dino" || kind == "conv", "encoder: kind '", kind, "', expected auto, dino or conv");
  return kind;
}

TokenHead::TokenHead(ParamScope scope, int64_t cin, int64_t cout, int64_t nf, int grid, Rng& rng)
    : cin_(cin), grid_(grid) {
  const int k = log2_exact(grid);
  PONY_CHECK(k >= 2, "encoder head '", scope.prefix(), "': token grid ", grid, " must be a power of two >= 4");
  PONY_CHECK(nf >= 4 && nf % 4 == 0, "encoder head '", scope.prefix(), "': width ", nf, " must be a multiple of 4");
  ParamScope net = scope.scope("network");
  const int stages = k - 2;
  for (int l = 0; l < stages; ++l) {
    conv_.emplace_back(net.scope(std::to_string(3 * l)), l == 0 ? cin : nf, nf, 4, 2, 1, false, rng);
    norm_.emplace_back(net.scope(std::to_string(3 * l + 1)), int(nf / 4), nf);
  }
  conv_.emplace_back(net.scope(std::to_string(3 * stages)), stages == 0 ? cin : nf, cout, 4, 1, 0, false, rng);
}

Var TokenHead::forward(const ParamVars& pv, Var x) const {
  PONY_CHECK(x.valid() && x.ndim() == 4 && x.shape()[1] == cin_ && x.shape()[2] == grid_ && x.shape()[3] == grid_,
             "encoder head: x ", x.valid() ? x.shape().str() : std::string("(empty)"), ", expected [N,", cin_, ",", grid_,
             ",", grid_, "]");
  Var h = x;
  for (size_t l = 0; l < norm_.size(); ++l) h = leaky_relu(norm_[l].forward(pv, conv_[l].forward(pv, h)), real(0.2));
  h = conv_.back().forward(pv, h);
  return reshape(h, Shape{h.shape()[0], h.shape()[1]});
}

Encoder::Encoder(ParamStore& store, const config::EncoderConfig& c, int image_size, bool dino_tokens, Rng& rng,
                 bool mirror_pose)
    : config_(c), kind_(resolve_encoder_kind(c.kind, dino_tokens)), image_size_(image_size), mirror_pose_(mirror_pose) {
  PONY_CHECK(c.feature_dim >= 4 && c.feature_dim % 4 == 0, "encoder: feature_dim ", c.feature_dim,
             " must be a positive multiple of 4 (GroupNorm of 4 channels per group)");
  PONY_CHECK(c.token_dim >= 1 && c.token_grid >= 4, "encoder: token_dim ", c.token_dim, " and token_grid ", c.token_grid,
             " out of range");
  ParamScope enc = store.scope("encoder");
  const int G = c.token_grid;
  if (kind_ == "conv") {
    PONY_CHECK(c.conv_width >= 1, "encoder: conv_width must be positive, got ", c.conv_width);
    const int k = image_size % G == 0 ? log2_exact(image_size / G) : -1;
    PONY_CHECK(k >= 1, "encoder: kind conv needs image_size / token_grid to be a power of two >= 2, got ", image_size,
               " / ", G);
    ParamScope stem = enc.scope("stem");
    int64_t in = 3 + 16;
    for (int l = 0; l < k; ++l) {
      const int64_t out = l == k - 1 ? int64_t(c.token_dim) : int64_t(c.conv_width) << l;
      stem_conv_.emplace_back(stem.scope(std::to_string(3 * l)), in, out, 4, 2, 1, false, rng);
      stem_norm_.emplace_back(stem.scope(std::to_string(3 * l + 1)), groups_for(out), out);
      in = out;
    }
  }
  const int64_t F = c.feature_dim;
  feat_out_ = TokenHead(enc.scope("feat_out"), c.token_dim, F, F, G, rng);
  feat_key_ = TokenHead(enc.scope("feat_key"), c.token_dim, F, F, G, rng);
  pose_ = TokenHead(enc.scope("pose"), c.token_dim, kPoseOutputs, F, G, rng);
}

EncoderOutput Encoder::forward(const ParamVars& pv, const FrameBatch& b) const {
  const int64_t N = b.frames(), G = config_.token_grid, C = config_.token_dim;
  Tape& t = pv.tape();
  EncoderOutput out;
  if (kind_ == "dino") {
    const Shape& s = b.tokens.shape();
    PONY_CHECK(b.tokens.numel() > 0 && s.ndim == 4 && s[0] == N && s[1] == G && s[2] == G && s[3] == 2 * C,
               "encoder (dino): FrameBatch.tokens ", s.str(), ", expected [", N, ",", G, ",", G, ",", 2 * C,
               "] (patch_out then patch_key channels)");
    Var tok = t.constant(b.tokens);
    Var patch_out = permute(slice(tok, 3, 0, C), {0, 3, 1, 2});
    out.tokens = slice(tok, 3, C, 2 * C);
    Var patch_key = permute(out.tokens, {0, 3, 1, 2});
    out.feat_out = feat_out_.forward(pv, patch_out);
    out.feat_key = feat_key_.forward(pv, patch_key);
    out.pose_raw = pose_.forward(pv, patch_key);
    if (mirror_pose_) {
      // [N,C,G,G]: axis 3 is image x. A tape op, so the step allocates nothing once warm.
      out.pose_raw = mul(add(out.pose_raw, mirror_pose_raw(pose_.forward(pv, flip(patch_key, 3)))), real(0.5));
    }
    return out;
  }
  PONY_CHECK(config_.kind != "auto" || b.tokens.numel() == 0,
             "encoder: built as conv (no DINO tokens) but the batch carries tokens ", b.tokens.shape().str());
  const int64_t S = image_size_;
  const Shape& rs = b.rgb.shape();
  PONY_CHECK(rs.ndim == 4 && rs[0] == N && rs[1] == S && rs[2] == S && rs[3] == 3, "encoder (conv): FrameBatch.rgb ",
             rs.str(), ", expected [", N, ",", S, ",", S, ",3]");
  const Shape& fs = b.feat.shape();
  PONY_CHECK(b.feat.numel() > 0 && fs.ndim == 4 && fs[0] == N && fs[1] == S && fs[2] == S && fs[3] == 16,
             "encoder (conv): FrameBatch.feat ", fs.str(), ", expected [", N, ",", S, ",", S,
             ",16] (the conv encoder reads the feat16 maps)");
  Var rgb = t.constant(b.rgb), feat = t.constant(b.feat);
  Var h = stem(pv, rgb, feat);
  out.tokens = permute(h, {0, 2, 3, 1});
  out.feat_out = feat_out_.forward(pv, h);
  out.feat_key = feat_key_.forward(pv, h);
  out.pose_raw = pose_.forward(pv, h);
  if (mirror_pose_) {
    Var mirrored = pose_.forward(pv, stem(pv, flip(rgb, 2), flip(feat, 2)));  // [N,S,S,c]: axis 2 is x
    out.pose_raw = mul(add(out.pose_raw, mirror_pose_raw(mirrored)), real(0.5));
  }
  return out;
}

Var Encoder::stem(const ParamVars& pv, Var rgb, Var feat) const {
  Var h = permute(concat({rgb * real(2) - real(1), feat}, 3), {0, 3, 1, 2});
  for (size_t l = 0; l < stem_conv_.size(); ++l)
    h = leaky_relu(stem_norm_[l].forward(pv, stem_conv_[l].forward(pv, h)), real(0.2));
  return h;
}

PONY_NS_END
