// nnops_cases.cpp: gradient checks of ops_nn: layer_norm and group_norm with and without
// weight/bias, conv2d over kernel sizes, strides, paddings and bias, and bilinear grid_sample with
// points inside, near the border and partly outside (gradients to both image and grid).
// Inputs are listed [x, weight?, bias?] and [x, grid]; missing optional inputs are passed as Var{}.
#include <cmath>

#include "autodiff/cases/cases.h"
#include "autodiff/ops_nn.h"

PONY_NS_BEGIN

namespace {

// Pushes a case whose inputs are x followed by the present ones of weight and bias; `call` gets
// x, weight, bias with empty Vars for the absent ones.
template <class Call>
void add_affine_case(GradcheckRegistry& r, const std::string& name, const Shape& xs, int64_t c, bool has_w,
                     bool has_b, Call call) {
  std::vector<Tensor> in{case_randn(name, 0, xs, 1.5)};
  // Shift the input so that the mean is not zero and the normalisation does real work.
  for (auto& v : in[0].values()) v += real(0.7);
  if (has_w) in.push_back(case_uniform(name, 1, Shape{c}, -1.5, 1.5));
  if (has_b) in.push_back(case_randn(name, 2, Shape{c}));
  r.push_back({name, in, {}, [=](Tape&, std::span<const Var> v) {
                 Var w = has_w ? v[1] : Var{};
                 Var b = has_b ? v[has_w ? 2 : 1] : Var{};
                 return call(v[0], w, b);
               }});
}

const char* affine_tag(bool w, bool b) { return w ? (b ? "wb" : "w") : (b ? "b" : "plain"); }

// Moves grid coordinates so that the unnormalised pixel coordinate ((g + 1) * size - 1) / 2 lies at
// least `margin` pixels from every integer: there the bilinear weights (and the in/out-of-image
// switch at -1 and size) have kinks.
void nudge_grid(Tensor& grid, int64_t H, int64_t W, double margin = 0.05) {
  for (int64_t i = 0; i < grid.numel(); ++i) {
    const double size = double(i % 2 == 0 ? W : H);
    double u = ((double(grid[i]) + 1) * size - 1) / 2;
    const double k = std::round(u);
    if (std::abs(u - k) < margin) u = u >= k ? k + margin : k - margin;
    grid[i] = real((2 * u + 1) / size - 1);
  }
}

void add_grid_case(GradcheckRegistry& r, const std::string& name, const Shape& xs, int64_t Ho, int64_t Wo,
                   double lo, double hi) {
  Tensor x = case_randn(name, 0, xs);
  Tensor g = case_uniform(name, 1, Shape{xs[0], Ho, Wo, 2}, lo, hi);
  nudge_grid(g, xs[2], xs[3]);
  r.push_back({name, {x, g}, {}, [](Tape&, std::span<const Var> v) { return grid_sample(v[0], v[1]); }});
}

}  // namespace

void register_nnops_cases(GradcheckRegistry& r) {
  for (const Shape& s : {Shape{5}, Shape{3, 4}, Shape{2, 3, 6}})
    for (int m = 0; m < 4; ++m) {
      const bool w = m & 1, b = m & 2;
      add_affine_case(r, "layer_norm/" + s.str() + "/" + affine_tag(w, b), s, s[-1], w, b,
                      [](Var x, Var wt, Var bs) { return layer_norm(x, wt, bs); });
    }
  // A large eps changes the result visibly, so a mistake in where eps enters would show.
  add_affine_case(r, "layer_norm/[3, 4]/eps0.5", Shape{3, 4}, 4, true, true,
                  [](Var x, Var wt, Var bs) { return layer_norm(x, wt, bs, real(0.5)); });

  for (int groups : {1, 2, 3, 6})
    for (int m : {0, 3, 1}) {
      if (m == 1 && groups != 3) continue;
      const bool w = m & 1, b = m & 2;
      add_affine_case(r, "group_norm/[2, 6, 3, 3]/g" + std::to_string(groups) + "/" + affine_tag(w, b),
                      Shape{2, 6, 3, 3}, 6, w, b,
                      [groups](Var x, Var wt, Var bs) { return group_norm(x, groups, wt, bs); });
    }
  for (int m : {0, 3, 2})
    add_affine_case(r, std::string("group_norm/[2, 4, 5]/g2/") + affine_tag(m & 1, m & 2), Shape{2, 4, 5}, 4,
                    m & 1, m & 2, [](Var x, Var wt, Var bs) { return group_norm(x, 2, wt, bs); });
  add_affine_case(r, "group_norm/[3, 4]/g2/wb", Shape{3, 4}, 4, true, true,
                  [](Var x, Var wt, Var bs) { return group_norm(x, 2, wt, bs); });
  add_affine_case(r, "group_norm/[2, 4, 2, 3]/g2/eps0.5", Shape{2, 4, 2, 3}, 4, true, true,
                  [](Var x, Var wt, Var bs) { return group_norm(x, 2, wt, bs, real(0.5)); });

  struct Conv {
    Shape x, w;
    int stride, pad;
    bool bias;
  };
  const Conv convs[] = {
      {{2, 3, 5, 6}, {4, 3, 3, 3}, 1, 1, true},   // same-size output
      {{2, 3, 5, 6}, {4, 3, 3, 3}, 1, 0, false},  // valid
      {{2, 3, 7, 6}, {2, 3, 3, 3}, 2, 1, true},   // strided, padded
      {{1, 2, 6, 5}, {3, 2, 3, 3}, 2, 0, false},  // strided, one sample
      {{1, 3, 4, 5}, {2, 3, 1, 1}, 1, 0, true},   // 1x1 on one sample (x is the column matrix)
      {{2, 3, 4, 5}, {2, 3, 1, 1}, 1, 0, false},  // 1x1 batched
      {{2, 2, 5, 4}, {3, 2, 1, 1}, 2, 1, true},   // 1x1 with stride and padding (zero border)
      {{2, 2, 5, 6}, {3, 2, 2, 3}, 1, 1, true},   // non-square kernel
      {{1, 1, 4, 4}, {1, 1, 3, 3}, 1, 1, false},  // single channel
  };
  for (const Conv& c : convs) {
    const std::string name = "conv2d/" + c.x.str() + "*" + c.w.str() + "/s" + std::to_string(c.stride) + "p" +
                             std::to_string(c.pad) + (c.bias ? "/b" : "");
    std::vector<Tensor> in{case_randn(name, 0, c.x), case_randn(name, 1, c.w, 0.5)};
    if (c.bias) in.push_back(case_randn(name, 2, Shape{c.w[0]}));
    const int stride = c.stride, pad = c.pad;
    const bool has_b = c.bias;
    r.push_back({name, in, {}, [=](Tape&, std::span<const Var> v) {
                   return conv2d(v[0], v[1], has_b ? v[2] : Var{}, stride, pad);
                 }});
  }
  // Only the input (or only the weight) needs a gradient: the column matrix is then not saved.
  {
    const std::string name = "conv2d/[2, 3, 5, 6]*[4, 3, 3, 3]/s2p1/x_only";
    std::vector<Tensor> in{case_randn(name, 0, Shape{2, 3, 5, 6}), case_randn(name, 1, Shape{4, 3, 3, 3}, 0.5),
                           case_randn(name, 2, Shape{4})};
    r.push_back({name, in, {true, false, false},
                 [](Tape&, std::span<const Var> v) { return conv2d(v[0], v[1], v[2], 2, 1); }});
    const std::string name2 = "conv2d/[2, 3, 5, 6]*[4, 3, 3, 3]/s1p1/w_only";
    std::vector<Tensor> in2{case_randn(name2, 0, Shape{2, 3, 5, 6}), case_randn(name2, 1, Shape{4, 3, 3, 3}, 0.5)};
    r.push_back({name2, in2, {false, true},
                 [](Tape&, std::span<const Var> v) { return conv2d(v[0], v[1], Var{}, 1, 1); }});
  }

  add_grid_case(r, "grid_sample/inside/[2, 3, 4, 5]->3x2", Shape{2, 3, 4, 5}, 3, 2, -0.7, 0.7);
  add_grid_case(r, "grid_sample/border/[1, 2, 5, 4]->4x6", Shape{1, 2, 5, 4}, 4, 6, -1.05, 1.05);
  add_grid_case(r, "grid_sample/outside/[2, 2, 3, 6]->5x3", Shape{2, 2, 3, 6}, 5, 3, -1.6, 1.6);
  add_grid_case(r, "grid_sample/upsample/[1, 3, 2, 3]->5x7", Shape{1, 3, 2, 3}, 5, 7, -1.2, 1.2);
  add_grid_case(r, "grid_sample/thin/[2, 1, 1, 4]->2x3", Shape{2, 1, 1, 4}, 2, 3, -1.3, 1.3);
}

PONY_NS_END
