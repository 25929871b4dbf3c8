// loss_cases.cpp: gradient checks of ops_loss: every loss under each reduction (mean, sum, none)
// on three shapes, with respect to pred and target; BCE with soft and hard targets and with
// weights broadcast from several shapes (the weight is checked too); BCE with logits also on
// logits of magnitude ~30. L1 draws pred - target away from 0 (its kink); BCE probabilities lie
// in (0.05, 0.95).
#include "autodiff/cases/cases.h"
#include "autodiff/ops_loss.h"

PONY_NS_BEGIN

namespace {

const std::pair<Reduction, const char*> kReductions[] = {
    {Reduction::kMean, "mean"}, {Reduction::kSum, "sum"}, {Reduction::kNone, "none"}};
const Shape kShapes[] = {Shape{7}, Shape{3, 4}, Shape{2, 3, 4}};

template <class Make>
void add_each(GradcheckRegistry& r, const std::string& loss, Make make) {
  for (const auto& [red, rname] : kReductions)
    for (const Shape& s : kShapes) make(r, loss + "/" + rname + "/" + s.str(), s, red);
}

}  // namespace

void register_loss_cases(GradcheckRegistry& r) {
  add_each(r, "l1_loss", [](GradcheckRegistry& reg, const std::string& n, const Shape& s, Reduction red) {
    Tensor t = case_randn(n, 0, s);
    Tensor d = case_uniform(n, 1, s, -1, 1);
    nudge_from(d, {0}, 0.05);
    Tensor p = t;
    for (int64_t i = 0; i < p.numel(); ++i) p[i] += d[i];
    reg.push_back({n, {p, t}, {}, [red](Tape&, std::span<const Var> in) { return l1_loss(in[0], in[1], red); }});
  });
  add_each(r, "mse_loss", [](GradcheckRegistry& reg, const std::string& n, const Shape& s, Reduction red) {
    reg.push_back({n, {case_randn(n, 0, s), case_randn(n, 1, s)}, {},
                   [red](Tape&, std::span<const Var> in) { return mse_loss(in[0], in[1], red); }});
  });
  add_each(r, "bce_loss", [](GradcheckRegistry& reg, const std::string& n, const Shape& s, Reduction red) {
    reg.push_back({n, {case_uniform(n, 0, s, 0.05, 0.95), case_uniform(n, 1, s, 0, 1)}, {},
                   [red](Tape&, std::span<const Var> in) { return bce_loss(in[0], in[1], red); }});
  });
  add_each(r, "bce_loss/hard", [](GradcheckRegistry& reg, const std::string& n, const Shape& s, Reduction red) {
    Tensor t = case_uniform(n, 1, s, 0, 1);
    for (auto& v : t.values()) v = v > real(0.5) ? real(1) : real(0);
    reg.push_back({n, {case_uniform(n, 0, s, 0.05, 0.95), t}, {},
                   [red](Tape&, std::span<const Var> in) { return bce_loss(in[0], in[1], red); }});
  });
  // Weights: same shape, a suffix, a 0-dim scalar, and a middle size-1 pattern.
  const std::pair<Shape, Shape> weighted[] = {{Shape{3, 4}, Shape{3, 4}},
                                              {Shape{2, 3, 4}, Shape{4}},
                                              {Shape{3, 4}, Shape{}},
                                              {Shape{2, 3, 4}, Shape{2, 1, 4}}};
  for (const auto& [red, rname] : kReductions)
    for (const auto& [sp, sw] : weighted) {
      const std::string n = std::string("bce_loss/weight/") + rname + "/" + sp.str() + "x" + sw.str();
      r.push_back({n, {case_uniform(n, 0, sp, 0.05, 0.95), case_uniform(n, 1, sp, 0, 1), case_uniform(n, 2, sw, 0.5, 2)},
                   {}, [red](Tape&, std::span<const Var> in) { return bce_loss(in[0], in[1], in[2], red); }});
    }
  add_each(r, "bce_with_logits", [](GradcheckRegistry& reg, const std::string& n, const Shape& s, Reduction red) {
    reg.push_back({n, {case_randn(n, 0, s, 3), case_uniform(n, 1, s, 0, 1)}, {},
                   [red](Tape&, std::span<const Var> in) { return bce_with_logits_loss(in[0], in[1], red); }});
  });
  for (const auto& [red, rname] : kReductions) {
    const std::string n = std::string("bce_with_logits/large/") + rname + "/[3, 4]";
    Tensor x = case_randn(n, 0, Shape{3, 4}, 30);
    nudge_from(x, {0}, 0.5);
    r.push_back({n, {x, case_uniform(n, 1, Shape{3, 4}, 0, 1)}, {},
                 [red](Tape&, std::span<const Var> in) { return bce_with_logits_loss(in[0], in[1], red); }});
  }
}

PONY_NS_END
