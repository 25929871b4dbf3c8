// linalg_cases.cpp: gradient checks of ops_linalg: matmul over the four transpose combinations on
// plain, batched and broadcast-batch shapes (shared operands sum their gradient over the batch),
// an operand used twice, and linear with and without bias on 1-D, 2-D and 3-D x.
#include "autodiff/cases/cases.h"
#include "autodiff/ops_linalg.h"

PONY_NS_BEGIN

namespace {

// Stored shape of an operand whose last two dims are [rows, cols] in op() form.
Shape stored(Shape s, bool trans) {
  if (trans) std::swap(s.dims[s.ndim - 2], s.dims[s.ndim - 1]);
  return s;
}

std::string flags(bool ta, bool tb) { return std::string(ta ? "T" : "N") + (tb ? "T" : "N"); }

// a_op [..., M, K] and b_op [..., K, N] are the shapes as multiplied; each combination of trans flags
// stores the operands accordingly.
void add_matmul(GradcheckRegistry& r, const Shape& a_op, const Shape& b_op) {
  for (int ta = 0; ta < 2; ++ta)
    for (int tb = 0; tb < 2; ++tb) {
      const Shape sa = stored(a_op, ta), sb = stored(b_op, tb);
      const std::string n = "matmul/" + flags(ta, tb) + "/" + sa.str() + "x" + sb.str();
      r.push_back({n, {case_randn(n, 0, sa), case_randn(n, 1, sb)}, {},
                   [ta, tb](Tape&, std::span<const Var> in) { return matmul(in[0], in[1], ta, tb); }});
    }
}

void add_linear(GradcheckRegistry& r, const Shape& xs, int64_t out, bool bias, bool x_grad = true) {
  const int64_t in = xs.dims[xs.ndim - 1];
  const std::string n = std::string("linear/") + (bias ? "bias/" : "nobias/") + (x_grad ? "" : "xconst/") + xs.str() +
                        "x[" + std::to_string(out) + ", " + std::to_string(in) + "]";
  std::vector<Tensor> inputs{case_randn(n, 0, xs), case_randn(n, 1, Shape{out, in})};
  std::vector<bool> diff{x_grad, true};
  if (bias) {
    inputs.push_back(case_randn(n, 2, Shape{out}));
    diff.push_back(true);
  }
  r.push_back({n, inputs, diff, [bias](Tape&, std::span<const Var> in) {
                 return bias ? linear(in[0], in[1], in[2]) : linear(in[0], in[1]);
               }});
}

}  // namespace

void register_linalg_cases(GradcheckRegistry& r) {
  // Plain products, including degenerate 1-wide dims.
  add_matmul(r, Shape{3, 4}, Shape{4, 5});
  add_matmul(r, Shape{1, 3}, Shape{3, 1});
  add_matmul(r, Shape{4, 1}, Shape{1, 3});
  // Same batch on both sides.
  add_matmul(r, Shape{2, 3, 4}, Shape{2, 4, 5});
  // Shared b across a 2-D batch (the folded single-gemm path when a is not transposed).
  add_matmul(r, Shape{2, 3, 4, 5}, Shape{5, 6});
  // Shared a across b's batch.
  add_matmul(r, Shape{3, 4}, Shape{2, 4, 5});
  // Both broadcast: a shared along dim 1, b along dim 0; b's batch given with a leading 1.
  add_matmul(r, Shape{2, 1, 3, 4}, Shape{1, 3, 4, 2});
  add_matmul(r, Shape{2, 1, 2, 3}, Shape{3, 3, 2});

  // One node as both operands: x^T x and x x^T.
  r.push_back({"matmul/same_operand/xTx/[4, 3]", {case_randn("matmul/xTx", 0, Shape{4, 3})}, {},
               [](Tape&, std::span<const Var> in) { return matmul(in[0], in[0], true, false); }});
  r.push_back({"matmul/same_operand/xxT/[2, 3, 4]", {case_randn("matmul/xxT", 0, Shape{2, 3, 4})}, {},
               [](Tape&, std::span<const Var> in) { return matmul(in[0], in[0], false, true); }});
  // Only one side differentiable.
  {
    const std::string n = "matmul/b_const/[2, 3, 4]x[4, 5]";
    r.push_back({n, {case_randn(n, 0, Shape{2, 3, 4}), case_randn(n, 1, Shape{4, 5})}, {true, false},
                 [](Tape&, std::span<const Var> in) { return matmul(in[0], in[1]); }});
  }

  for (bool bias : {true, false}) {
    add_linear(r, Shape{5, 4}, 3, bias);
    add_linear(r, Shape{2, 3, 4}, 5, bias);
    add_linear(r, Shape{4}, 3, bias);
    add_linear(r, Shape{3, 70}, 66, bias);  // bias column sum crosses a 64-column tile
    add_linear(r, Shape{5, 4}, 3, bias, false);
  }
}

PONY_NS_END
