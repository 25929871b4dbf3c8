// shape_cases.cpp: gradient checks of ops_shape: reshape (with -1), permute, transpose, concat of
// three parts along first/middle/last axes, slices with steps and negative bounds, flips, index_select,
// gather and scatter_add with repeated indices (so accumulation is exercised), expand with added
// leading dims, unsqueeze and squeeze. Index inputs are not differentiated.
#include <cmath>

#include "autodiff/cases/cases.h"
#include "autodiff/ops_shape.h"

PONY_NS_BEGIN

namespace {

using Fn = std::function<Var(Var)>;

void add_unary(GradcheckRegistry& r, const std::string& name, const Shape& s, Fn f) {
  const std::string n = name + "/" + s.str();
  r.push_back({n, {case_randn(n, 0, s)}, {}, [f](Tape&, std::span<const Var> in) { return f(in[0]); }});
}

// Integral indices in [0, size), drawn so that values repeat when numel > size.
Tensor indices(const std::string& name, const Shape& s, int64_t size) {
  Tensor t = case_uniform(name, 9, s, 0, double(size));
  for (auto& v : t.values()) v = std::min(real(size - 1), std::floor(v));
  return t;
}

// f(a, idx): a differentiable, idx constant.
void add_indexed(GradcheckRegistry& r, const std::string& name, const Shape& as, const Shape& is, int64_t size,
                 std::function<Var(Var, Var)> f) {
  const std::string n = name + "/" + as.str() + "/idx" + is.str();
  r.push_back({n, {case_randn(n, 0, as), indices(n, is, size)}, {true, false},
               [f](Tape&, std::span<const Var> in) { return f(in[0], in[1]); }});
}

void add_concat(GradcheckRegistry& r, const Shape& s0, const Shape& s1, const Shape& s2, int axis) {
  const std::string n = "concat/axis" + std::to_string(axis) + "/" + s0.str() + s1.str() + s2.str();
  r.push_back({n, {case_randn(n, 0, s0), case_randn(n, 1, s1), case_randn(n, 2, s2)}, {},
               [axis](Tape&, std::span<const Var> in) { return concat(in, axis); }});
}

void add_scatter(GradcheckRegistry& r, const Shape& bs, int axis, const Shape& is, const Shape& ss) {
  const std::string n =
      "scatter_add/axis" + std::to_string(axis) + "/" + bs.str() + "/idx" + is.str() + "/src" + ss.str();
  const int ax = axis < 0 ? axis + bs.ndim : axis;
  r.push_back({n, {case_randn(n, 0, bs), indices(n, is, bs.dims[ax]), case_randn(n, 1, ss)}, {true, false, true},
               [axis](Tape&, std::span<const Var> in) { return scatter_add(in[0], axis, in[1], in[2]); }});
}

}  // namespace

void register_shape_cases(GradcheckRegistry& r) {
  add_unary(r, "reshape/4,-1", Shape{2, 3, 4}, [](Var x) { return reshape(x, {4, -1}); });
  add_unary(r, "reshape/-1", Shape{2, 3, 4}, [](Var x) { return reshape(x, {-1}); });
  add_unary(r, "reshape/shape", Shape{6, 4}, [](Var x) { return reshape(x, Shape{2, 1, 12}); });
  add_unary(r, "reshape/to_scalar", Shape{1, 1}, [](Var x) { return reshape(x, Shape{}); });

  add_unary(r, "permute/2,0,1", Shape{2, 3, 4}, [](Var x) { return permute(x, {2, 0, 1}); });
  add_unary(r, "permute/3,1,0,2", Shape{2, 3, 4, 5}, [](Var x) { return permute(x, {3, 1, 0, 2}); });
  add_unary(r, "permute/identity", Shape{3, 2}, [](Var x) { return permute(x, {0, 1}); });
  add_unary(r, "transpose/0,1", Shape{3, 4}, [](Var x) { return transpose(x, 0, 1); });
  add_unary(r, "transpose/-1,0", Shape{2, 3, 4}, [](Var x) { return transpose(x, -1, 0); });
  add_unary(r, "transpose/1,2", Shape{2, 3, 4, 2}, [](Var x) { return transpose(x, 1, 2); });

  add_concat(r, Shape{2, 3, 4}, Shape{1, 3, 4}, Shape{3, 3, 4}, 0);
  add_concat(r, Shape{2, 1, 4}, Shape{2, 3, 4}, Shape{2, 2, 4}, 1);
  add_concat(r, Shape{2, 3, 1}, Shape{2, 3, 2}, Shape{2, 3, 3}, 2);
  add_concat(r, Shape{2, 3, 1}, Shape{2, 3, 2}, Shape{2, 3, 3}, -1);
  add_concat(r, Shape{3}, Shape{1}, Shape{2}, 0);

  add_unary(r, "slice/ax1/1:6:2", Shape{5, 6}, [](Var x) { return slice(x, 1, 1, 6, 2); });
  add_unary(r, "slice/ax0/-4:-1", Shape{5, 6}, [](Var x) { return slice(x, 0, -4, -1); });
  add_unary(r, "slice/ax1/-5:5:2", Shape{4, 6, 3}, [](Var x) { return slice(x, 1, -5, 5, 2); });
  add_unary(r, "slice/ax-1/0:100:3", Shape{2, 3, 7}, [](Var x) { return slice(x, -1, 0, 100, 3); });
  add_unary(r, "slice/ax2/-1:7", Shape{2, 3, 7}, [](Var x) { return slice(x, 2, -1, 7); });
  add_unary(r, "flip/ax2", Shape{2, 3, 5, 2}, [](Var x) { return flip(x, 2); });
  add_unary(r, "flip/ax-1", Shape{3, 4}, [](Var x) { return flip(x, -1); });
  add_unary(r, "flip/ax0/len1", Shape{1, 3}, [](Var x) { return flip(x, 0); });

  add_indexed(r, "index_select/ax0", Shape{5, 3}, Shape{7}, 5, [](Var a, Var i) { return index_select(a, 0, i); });
  add_indexed(r, "index_select/ax1", Shape{2, 5, 3}, Shape{6}, 5, [](Var a, Var i) { return index_select(a, 1, i); });
  add_indexed(r, "index_select/ax-1", Shape{2, 3, 4}, Shape{9}, 4,
              [](Var a, Var i) { return index_select(a, -1, i); });

  add_indexed(r, "gather/ax1", Shape{3, 4}, Shape{3, 7}, 4, [](Var a, Var i) { return gather(a, 1, i); });
  add_indexed(r, "gather/ax0", Shape{2, 3, 4}, Shape{5, 3, 4}, 2, [](Var a, Var i) { return gather(a, 0, i); });
  add_indexed(r, "gather/ax2/smaller", Shape{3, 4, 5}, Shape{2, 3, 8}, 5, [](Var a, Var i) { return gather(a, 2, i); });
  add_indexed(r, "gather/ax-2/smaller", Shape{3, 4, 5}, Shape{2, 6, 3}, 4,
              [](Var a, Var i) { return gather(a, -2, i); });

  add_scatter(r, Shape{3, 4}, 1, Shape{3, 6}, Shape{3, 6});
  add_scatter(r, Shape{3, 4}, 1, Shape{2, 5}, Shape{3, 6});  // index smaller than src and base
  add_scatter(r, Shape{2, 3, 4}, 0, Shape{5, 3, 4}, Shape{5, 3, 4});
  add_scatter(r, Shape{2, 3, 4}, -1, Shape{2, 2, 7}, Shape{2, 3, 8});

  add_unary(r, "expand/lead_and_stretch", Shape{3, 1}, [](Var x) { return expand(x, Shape{2, 3, 5}); });
  add_unary(r, "expand/lead_only", Shape{4}, [](Var x) { return expand(x, Shape{2, 3, 4}); });
  add_unary(r, "expand/lead_over_ones", Shape{1, 4}, [](Var x) { return expand(x, Shape{3, 2, 4}); });
  add_unary(r, "expand/middle", Shape{2, 1, 4}, [](Var x) { return expand(x, Shape{2, 3, 4}); });
  add_unary(r, "expand/scalar", Shape{}, [](Var x) { return expand(x, Shape{2, 3}); });
  add_unary(r, "expand/trailing", Shape{2, 3, 1}, [](Var x) { return expand(x, Shape{2, 3, 4}); });
  add_unary(r, "expand/middle_of_three", Shape{3, 1, 2}, [](Var x) { return expand(x, Shape{3, 4, 2}); });
  add_unary(r, "expand/same", Shape{2, 3}, [](Var x) { return expand(x, Shape{2, 3}); });

  add_unary(r, "unsqueeze/1", Shape{2, 3}, [](Var x) { return unsqueeze(x, 1); });
  add_unary(r, "unsqueeze/-1", Shape{2, 3}, [](Var x) { return unsqueeze(x, -1); });
  add_unary(r, "unsqueeze/0", Shape{2, 3}, [](Var x) { return unsqueeze(x, 0); });
  add_unary(r, "squeeze/1", Shape{2, 1, 3}, [](Var x) { return squeeze(x, 1); });
  add_unary(r, "squeeze/-1", Shape{2, 3, 1}, [](Var x) { return squeeze(x, -1); });

  // Composite: a transpose feeding a slice and a reshape, so views chain through the tape.
  add_unary(r, "shape_chain/transpose_slice_reshape", Shape{3, 4, 2}, [](Var x) {
    return reshape(slice(transpose(x, 0, 2), 1, 1, 4, 2), {-1, 3});
  });
}

PONY_NS_END
