// gradcheck.cpp: the finite-difference harness; see gradcheck.h.
#include "autodiff/gradcheck.h"

#include <algorithm>
#include <cmath>
#include <functional>
#include <sstream>

PONY_NS_BEGIN

namespace {

double dot(const Var& y, const Tensor& r) {
  double s = 0;
  const real* d = y.data();
  for (int64_t i = 0; i < r.numel(); ++i) s += double(d[i]) * double(r[i]);
  return s;
}

std::string describe_shapes(const GradcheckCase& c, const Shape& out) {
  std::ostringstream os;
  for (size_t i = 0; i < c.inputs.size(); ++i) os << (i ? " " : "") << c.inputs[i].shape().str();
  os << " -> " << out.str();
  return os.str();
}

}  // namespace

void nudge_from(Tensor& t, std::initializer_list<double> kinks, double margin) {
  for (auto& v : t.values())
    for (double k : kinks)
      if (std::abs(double(v) - k) < margin) v = real(double(v) >= k ? k + margin : k - margin);
}

GradcheckResult gradcheck(const GradcheckCase& c) {
  GradcheckResult res;
  res.name = c.name;
  try {
    const size_t n_in = c.inputs.size();
    auto checked = [&](size_t i) { return c.differentiable.empty() || c.differentiable[i]; };

    // Analytic vector-Jacobian product.
    Tape tape;
    std::vector<Var> vars;
    for (size_t i = 0; i < n_in; ++i) vars.push_back(tape.input(c.inputs[i], checked(i)));
    Var y = c.fn(tape, vars);
    res.shapes = describe_shapes(c, y.shape());
    Rng rng(std::hash<std::string>{}(c.name));
    Tensor r = Tensor::randn(y.shape(), rng);
    tape.backward(y, r.data());
    std::vector<Tensor> analytic;
    for (size_t i = 0; i < n_in; ++i) analytic.push_back(vars[i].grad_tensor());
    for (int64_t k = 0; k < y.numel(); ++k)
      if (!std::isfinite(double(y.data()[k]))) throw Error("output is not finite at element " + std::to_string(k));

    // Numeric: five-point stencil on s(x) = <r, f(x)>.
    Tape probe;
    std::vector<Tensor> x = c.inputs;
    auto s_at = [&]() {
      probe.clear();
      NoGradGuard ng;
      std::vector<Var> pv;
      for (size_t i = 0; i < n_in; ++i) pv.push_back(probe.constant(x[i]));
      return dot(c.fn(probe, pv), r);
    };
    const double h = c.options.step;
    bool ok = true;
    for (size_t i = 0; i < n_in; ++i) {
      if (!checked(i)) continue;
      for (int64_t j = 0; j < x[i].numel(); ++j) {
        const real x0 = x[i][j];
        double s[4];
        const double offsets[4] = {-2, -1, 1, 2};
        for (int k = 0; k < 4; ++k) {
          x[i][j] = real(double(x0) + offsets[k] * h);
          s[k] = s_at();
        }
        x[i][j] = x0;
        const double numeric = (s[0] - 8 * s[1] + 8 * s[2] - s[3]) / (12 * h);
        const double a = double(analytic[i][j]);
        const double abs_err = std::abs(a - numeric);
        // The denominator never drops below the round-off floor over rel_tol, so near-zero
        // gradients are judged against the difference quotient's own noise (see gradcheck.h).
        const double scale = std::max({1.0, std::abs(s[1]), std::abs(s[2])});
        const double denom =
            std::max({std::abs(a) + std::abs(numeric), 1e-12, c.options.abs_floor * scale / c.options.rel_tol});
        const double rel_err = abs_err / denom;
        res.max_abs_err = std::max(res.max_abs_err, abs_err);
        ++res.checked;
        if (rel_err > res.max_rel_err) {
          res.max_rel_err = rel_err;
          if (rel_err > c.options.rel_tol) {
            std::ostringstream os;
            os << "input " << i << " element " << j << ": analytic " << a << " numeric " << numeric;
            res.error = os.str();
          }
        }
        if (!(rel_err <= c.options.rel_tol)) ok = false;  // also catches NaN
      }
    }
    res.ok = ok;
  } catch (const std::exception& e) {
    res.ok = false;
    res.error = e.what();
  }
  return res;
}

PONY_NS_END
