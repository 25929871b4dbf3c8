// reduce_cases.cpp: gradient checks of ops_reduce: sum, mean and max over axis sets (first,
// middle, last, several, negative, all; keepdim both ways) on shapes of 1 to 6 dims, including
// an inner size above the 64-lane block and size-1 axes; softmax and log_softmax along every
// kind of axis, also on inputs of magnitude ~50 and offset by 1000 (stability).
// Max inputs are a shuffled grid with gap 0.05, far wider than the difference step.
#include <algorithm>
#include <numeric>
#include <vector>

#include "autodiff/cases/cases.h"
#include "autodiff/ops_elementwise.h"
#include "autodiff/ops_reduce.h"

PONY_NS_BEGIN

namespace {

std::string axes_str(const std::vector<int>& axes) {
  std::string s = "{";
  for (size_t i = 0; i < axes.size(); ++i) {
    if (i) s += ',';
    s += std::to_string(axes[i]);
  }
  s += '}';
  return s;
}

// Distinct values 0.05 apart in a random order: no near-ties for max.
Tensor distinct_values(const std::string& name, const Shape& shape) {
  Tensor u = case_uniform(name, 0, shape, 0, 1);
  std::vector<int64_t> order(static_cast<size_t>(u.numel()));
  std::iota(order.begin(), order.end(), int64_t(0));
  std::sort(order.begin(), order.end(), [&](int64_t a, int64_t b) { return u[a] < u[b]; });
  Tensor x(shape);
  for (size_t k = 0; k < order.size(); ++k) x[order[k]] = real(0.05 * (double(k) - 0.5 * double(order.size())));
  return x;
}

void add_reductions(GradcheckRegistry& r, const Shape& s, const std::vector<int>& axes) {
  for (bool keep : {false, true}) {
    std::string tail = "/";
    tail += s.str();
    tail += axes_str(axes);
    if (keep) tail += "/keep";
    r.push_back({"sum" + tail, {case_randn("sum" + tail, 0, s)}, {}, [axes, keep](Tape&, std::span<const Var> in) {
                   return sum(in[0], std::span<const int>(axes), keep);
                 }});
    r.push_back({"mean" + tail, {case_randn("mean" + tail, 0, s)}, {}, [axes, keep](Tape&, std::span<const Var> in) {
                   return mean(in[0], std::span<const int>(axes), keep);
                 }});
    r.push_back({"max" + tail, {distinct_values("max" + tail, s)}, {}, [axes, keep](Tape&, std::span<const Var> in) {
                   return max(in[0], std::span<const int>(axes), keep);
                 }});
  }
}

void add_softmaxes(GradcheckRegistry& r, const std::string& tag, const Shape& s, int axis, double scale,
                   double offset = 0) {
  const std::string tail = "/" + (tag.empty() ? tag : tag + "/") + s.str() + "/axis" + std::to_string(axis);
  auto input = [&](const std::string& n) {
    Tensor x = case_randn(n, 0, s, scale);
    for (auto& v : x.values()) v += real(offset);
    return x;
  };
  r.push_back({"softmax" + tail, {input("softmax" + tail)}, {},
               [axis](Tape&, std::span<const Var> in) { return softmax(in[0], axis); }});
  r.push_back({"log_softmax" + tail, {input("log_softmax" + tail)}, {},
               [axis](Tape&, std::span<const Var> in) { return log_softmax(in[0], axis); }});
}

}  // namespace

void register_reduce_cases(GradcheckRegistry& r) {
  const std::vector<std::pair<Shape, std::vector<std::vector<int>>>> combos = {
      {Shape{7}, {{0}, {-1}, {}}},
      {Shape{3, 4}, {{0}, {1}, {-1}, {0, 1}, {}}},
      {Shape{2, 3, 4}, {{0}, {1}, {2}, {-1}, {0, 2}, {1, 2}, {0, 1}, {-1, -3}, {2, 0, 1}}},
      {Shape{2, 3, 4, 5}, {{1, 2}, {0, 2}, {1, 3}, {-1, 0}, {0, 1, 2, 3}}},
      {Shape{2, 1, 3, 2, 2, 3}, {{2}, {0, 3, 5}, {1, 2}, {-2}, {}}},
      {Shape{2, 3, 70}, {{1}, {0}, {0, 2}}},  // inner 70: two lane blocks
      {Shape{2, 3, 2, 70}, {{0, 2}}},        // non-contiguous axes, 70 kept lanes
      {Shape{4, 1, 5}, {{1}, {0, 1}}},       // reducing a size-1 axis
  };
  for (const auto& [s, axes_list] : combos)
    for (const auto& axes : axes_list) add_reductions(r, s, axes);

  // Whole-tensor overloads, including 0-dim and one-element inputs.
  for (const Shape& s : {Shape{}, Shape{1}, Shape{3, 4}, Shape{2, 3, 4}}) {
    const std::string n = s.str();
    r.push_back({"sum/all" + n, {case_randn("sum/all" + n, 0, s)}, {},
                 [](Tape&, std::span<const Var> in) { return sum(in[0]); }});
    r.push_back({"mean/all" + n, {case_randn("mean/all" + n, 0, s)}, {},
                 [](Tape&, std::span<const Var> in) { return mean(in[0]); }});
  }
  // keepdim results broadcast back against their input; a reduction of a product.
  r.push_back({"sum/keep_broadcast/[3, 4]", {case_randn("sum/keep_broadcast", 0, Shape{3, 4})}, {},
               [](Tape&, std::span<const Var> in) { return sum(in[0], {1}, true) * in[0]; }});
  r.push_back({"mean/of_square/[2, 3, 4]", {case_randn("mean/of_square", 0, Shape{2, 3, 4})}, {},
               [](Tape&, std::span<const Var> in) { return mean(in[0] * in[0], {0, 2}); }});
  r.push_back({"max/minus_softmax/[3, 5]", {distinct_values("max/minus_softmax", Shape{3, 5})}, {},
               [](Tape&, std::span<const Var> in) { return in[0] - max(in[0], {-1}, true); }});

  add_softmaxes(r, "", Shape{5}, 0, 1);
  add_softmaxes(r, "", Shape{5}, -1, 1);
  for (int axis : {0, 1, -1}) add_softmaxes(r, "", Shape{3, 4}, axis, 1);
  for (int axis : {0, 1, 2, -2}) add_softmaxes(r, "", Shape{2, 3, 4}, axis, 1.5);
  add_softmaxes(r, "", Shape{2, 3, 4, 5}, 2, 1);
  add_softmaxes(r, "", Shape{2, 1, 2, 3, 1, 2}, -2, 1);
  add_softmaxes(r, "", Shape{2, 3, 70}, 1, 1);  // two lane blocks
  add_softmaxes(r, "", Shape{2, 3, 70}, 2, 1);
  add_softmaxes(r, "", Shape{2, 1, 3}, 1, 1);   // size-1 axis: constant output
  add_softmaxes(r, "", Shape{}, 0, 1);          // 0-dim
  // Stability: a spread of ~50 (most probabilities underflow towards 0) and an offset of 1000
  // (exp overflows without the max subtraction).
  add_softmaxes(r, "large", Shape{3, 6}, -1, 50);
  add_softmaxes(r, "large", Shape{3, 6}, 0, 50);
  add_softmaxes(r, "offset", Shape{2, 5}, -1, 1, 1000);
  add_softmaxes(r, "offset", Shape{4, 3, 2}, 1, 2, -1000);
}

PONY_NS_END
