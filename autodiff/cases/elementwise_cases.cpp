// elementwise_cases.cpp: gradient checks of ops_elementwise: every unary op on two shapes with
// inputs drawn inside its domain and away from its kinks, binary ops over broadcasting patterns,
// scalar overloads, where, and a value used twice.
#include "autodiff/cases/cases.h"
#include "autodiff/ops_elementwise.h"

PONY_NS_BEGIN

namespace {

using Unary = std::function<Var(Var)>;

void add_unary(GradcheckRegistry& r, const std::string& name, Unary f, double lo, double hi,
               std::initializer_list<double> kinks = {}) {
  for (const Shape& s : {Shape{7}, Shape{2, 3, 4}}) {
    const std::string n = name + "/" + s.str();
    Tensor x = case_uniform(n, 0, s, lo, hi);
    if (kinks.size()) nudge_from(x, kinks, 0.02);
    r.push_back({n, {x}, {}, [f](Tape&, std::span<const Var> in) { return f(in[0]); }});
  }
}

void add_binary(GradcheckRegistry& r, const std::string& name, std::function<Var(Var, Var)> f, bool positive_b) {
  const std::pair<Shape, Shape> pairs[] = {
      {Shape{3, 4}, Shape{3, 4}},        // same shape
      {Shape{3, 4}, Shape{}},            // scalar operand
      {Shape{}, Shape{2, 3}},            // scalar first
      {Shape{2, 3, 4}, Shape{4}},        // bias-like suffix
      {Shape{4}, Shape{2, 3, 4}},        // suffix first
      {Shape{2, 1, 4}, Shape{3, 1}},     // both stretch
      {Shape{2, 3, 1}, Shape{1, 3, 5}},  // general
      {Shape{5, 3}, Shape{5, 1}},        // prefix: a per-row scalar (albedo x shading)
      {Shape{2, 1, 1}, Shape{2, 3, 4}},  // prefix first
      {Shape{4, 3, 5}, Shape{4, 1, 5}},  // middle stretch: tangents times an activation's slope
      {Shape{4, 1, 5}, Shape{4, 3, 1}},  // both stretch, neither along dim 0
  };
  for (const auto& [sa, sb] : pairs) {
    const std::string n = name + "/" + sa.str() + "x" + sb.str();
    Tensor a = case_randn(n, 0, sa);
    Tensor b = positive_b ? case_uniform(n, 1, sb, 0.5, 2.0) : case_randn(n, 1, sb);
    r.push_back({n, {a, b}, {}, [f](Tape&, std::span<const Var> in) { return f(in[0], in[1]); }});
  }
}

}  // namespace

void register_elementwise_cases(GradcheckRegistry& r) {
  add_unary(r, "neg", [](Var x) { return neg(x); }, -2, 2);
  add_unary(r, "exp", [](Var x) { return exp(x); }, -2, 2);
  add_unary(r, "log", [](Var x) { return log(x); }, 0.2, 3);
  add_unary(r, "sqrt", [](Var x) { return sqrt(x); }, 0.2, 3);
  add_unary(r, "rsqrt", [](Var x) { return rsqrt(x); }, 0.2, 3);
  add_unary(r, "pow2.5", [](Var x) { return pow(x, 2.5); }, 0.2, 2);
  add_unary(r, "pow-1.5", [](Var x) { return pow(x, -1.5); }, 0.3, 2);
  add_unary(r, "pow3", [](Var x) { return pow(x, 3); }, -2, 2);
  add_unary(r, "abs", [](Var x) { return abs(x); }, -2, 2, {0});
  add_unary(r, "square", [](Var x) { return square(x); }, -2, 2);
  add_unary(r, "relu", [](Var x) { return relu(x); }, -2, 2, {0});
  add_unary(r, "leaky_relu", [](Var x) { return leaky_relu(x, 0.2); }, -2, 2, {0});
  add_unary(r, "gelu", [](Var x) { return gelu(x); }, -3, 3);
  add_unary(r, "gelu_tanh", [](Var x) { return gelu_tanh(x); }, -3, 3);
  add_unary(r, "sigmoid", [](Var x) { return sigmoid(x); }, -4, 4);
  add_unary(r, "sigmoid_large", [](Var x) { return sigmoid(x); }, -30, 30);
  add_unary(r, "tanh", [](Var x) { return tanh(x); }, -3, 3);
  add_unary(r, "softplus", [](Var x) { return softplus(x); }, -4, 4);
  add_unary(r, "softplus_beta10", [](Var x) { return softplus(x, 10, 20); }, -1, 3, {2.0});
  add_unary(r, "sin", [](Var x) { return sin(x); }, -4, 4);
  add_unary(r, "cos", [](Var x) { return cos(x); }, -4, 4);
  add_unary(r, "clamp", [](Var x) { return clamp(x, -0.5, 0.7); }, -2, 2, {-0.5, 0.7});
  add_unary(r, "add_scalar", [](Var x) { return x + real(1.5); }, -2, 2);
  add_unary(r, "mul_scalar", [](Var x) { return x * real(-2.5); }, -2, 2);
  add_unary(r, "rsub_scalar", [](Var x) { return real(3) - x; }, -2, 2);
  add_unary(r, "chain_sin_exp_mul", [](Var x) { return sin(exp(x)) * x; }, -1, 1);
  add_unary(r, "used_twice", [](Var x) { return x * x + x; }, -2, 2);

  add_binary(r, "add", [](Var a, Var b) { return a + b; }, false);
  add_binary(r, "sub", [](Var a, Var b) { return a - b; }, false);
  add_binary(r, "mul", [](Var a, Var b) { return a * b; }, false);
  add_binary(r, "div", [](Var a, Var b) { return a / b; }, true);

  {
    const Shape s{3, 4};
    Tensor c = case_randn("where", 0, s);
    for (auto& v : c.values()) v = v > 0 ? real(1) : real(0);
    Tensor a = case_randn("where", 1, s), b = case_randn("where", 2, Shape{4});
    r.push_back({"where/[3, 4]x[3, 4]x[4]", {c, a, b}, {false, true, true},
                 [](Tape&, std::span<const Var> in) { return where(in[0], in[1], in[2]); }});
  }
}

PONY_NS_END
