// kink_distance.cpp: see kink_distance.h.
#include "nn/cases/kink_distance.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>

#include "nn/fused_linear.h"

PONY_NS_BEGIN

double kink_distance(const Tape& t, const KinkScan& s) {
  double m = std::numeric_limits<double>::infinity();
  auto scan = [&](const real* v, int64_t n) {
    for (int64_t i = 0; i < n; ++i) m = std::min(m, std::abs(double(v[i])));
  };
  for (size_t id = 0; id < t.size(); ++id) {
    const Node& n = t.node(static_cast<int32_t>(id));
    if (s.only_requires_grad && !n.requires_grad) continue;
    const std::string op = n.op;
    if (op == "relu" || (s.leaky_relu && op == "leaky_relu") || (s.abs && op == "abs") || (s.step && op == "step")) {
      scan(t.input(n, 0).value, t.input(n, 0).numel());
    } else if (op == "linear_act") {
      const Activation a = linear_act_activation(n);
      if (a != Activation::kRelu && a != Activation::kLeakyRelu) continue;
      const Node& x = t.input(n, 0);
      const Node& w = t.input(n, 1);
      const real* b = n.in_count > 2 ? t.input(n, 2).value : nullptr;
      const int64_t O = w.shape[0], I = w.shape[1], R = x.numel() / I;
      for (int64_t r = 0; r < R; ++r)
        for (int64_t o = 0; o < O; ++o) {
          double z = b ? double(b[o]) : 0.0;
          for (int64_t i = 0; i < I; ++i) z += double(x.value[r * I + i]) * double(w.value[o * I + i]);
          m = std::min(m, std::abs(z));
        }
    }
  }
  return m;
}

PONY_NS_END
