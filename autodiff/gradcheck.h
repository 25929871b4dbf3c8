// gradcheck.h: checks the analytic gradient of any op or module against central finite differences.
//
// A case is a function of some input tensors that builds a graph on a tape and returns one output.
// The check draws a random cotangent r (seeded from the case name), takes the analytic
// vector-Jacobian product r^T J by tape.backward, and compares every element of it with the
// five-point central difference of s(x) = <r, f(x)>:
//   ds/dx_j ~ (s(x - 2h e_j) - 8 s(x - h e_j) + 8 s(x + h e_j) - s(x + 2h e_j)) / 12h,
// whose truncation error is O(h^4) (about 1e-16 at h = 1e-4), far below the tolerance.
// Error metric per element: |a - b| / max(|a| + |b|, 1e-12, abs_floor * max(1, |s|) / rel_tol).
// The third term is the round-off floor of the difference quotient (double round-off in s is
// ~1e-16 |s|, divided by h it is ~1e-12 |s|; abs_floor = 1e-10 leaves a margin of 100): without
// it an exact zero gradient could never pass. For gradients above 1e-4 |s| it is the plain metric
// |a - b| / max(|a| + |b|, 1e-12). A case passes when every element is at most rel_tol = 1e-6.
// Meant for double builds (pony::f64); the float build compiles it too.
// Kinks: the case author draws inputs away from them (see nudge_from()).
#pragma once
#include <functional>
#include <span>
#include <string>
#include <vector>

#include "autodiff/tape.h"
#include "autodiff/tensor.h"

PONY_NS_BEGIN

struct GradcheckOptions {
  double step = 1e-4;
  double rel_tol = 1e-6;
  double abs_floor = 1e-10;
};

using GradcheckFn = std::function<Var(Tape& tape, std::span<const Var> inputs)>;

struct GradcheckCase {
  std::string name;
  std::vector<Tensor> inputs;
  std::vector<bool> differentiable;  // empty: every input is checked
  GradcheckFn fn;
  GradcheckOptions options{};
};

struct GradcheckResult {
  std::string name;
  std::string shapes;       // input shapes -> output shape
  double max_abs_err = 0;
  double max_rel_err = 0;
  int64_t checked = 0;      // number of gradient elements compared
  bool ok = false;
  std::string error;        // exception text, or the worst element's location
};

GradcheckResult gradcheck(const GradcheckCase& c);

// Moves values that lie within `margin` of any of `kinks` away from them (to kink +- margin),
// so that finite differences do not straddle a non-differentiable point.
void nudge_from(Tensor& t, std::initializer_list<double> kinks, double margin = 1e-2);

// The registry: each module appends its cases; `pony gradcheck` runs them all.
using GradcheckRegistry = std::vector<GradcheckCase>;

PONY_NS_END
