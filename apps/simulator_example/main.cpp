// main.cpp: a tiny "simulator" that embeds Ponymation through its installed CMake package.
//
// A ball is thrown from the origin with launch velocity v0 (a parameter, shape [2]: x and height),
// falls under gravity with linear drag, and is integrated with explicit Euler steps recorded on a
// tape. Gradient descent on v0 makes the ball land on a target: the loss is the squared distance
// between the final position and the target. The tape is cleared and reused every step, as in a
// training loop. Exits 0 only if the loss decreased.
#include <cstdio>
#include <exception>

#include "autodiff/ops_elementwise.h"
#include "autodiff/tape.h"
#include "autodiff/tensor.h"

namespace {

using pony::real;
using pony::Shape;
using pony::Tape;
using pony::Tensor;
using pony::Var;

constexpr int kSteps = 40;        // Euler steps per throw
constexpr real kDt = real(0.05);  // seconds
constexpr real kDrag = real(0.3); // 1/s

// Integrates one throw on the tape; returns the per-axis squared error to the target, shape [2].
Var simulate(Tape& tape, Var v0, const Tensor& gravity, const Tensor& target) {
  Var g = tape.constant(gravity);
  Var p = tape.constant(Tensor(Shape{2}));
  Var v = v0;
  for (int s = 0; s < kSteps; ++s) {
    v = v * (real(1) - kDt * kDrag) + g * kDt;
    p = p + v * kDt;
  }
  Var d = p - tape.constant(target);
  return d * d;
}

real total(Var squared_error) { return squared_error.data()[0] + squared_error.data()[1]; }

}  // namespace

int main() {
  try {
    const Tensor gravity(Shape{2}, {real(0), real(-9.81)});
    const Tensor target(Shape{2}, {real(3), real(0.5)});
    Tensor v0(Shape{2}, {real(1), real(1)});  // the parameter
    Tensor grad(Shape{2});
    const Tensor seed = Tensor::full(Shape{2}, 1);  // d(sum of the two errors)/d(each error) = 1
    const real lr = real(0.05);
    Tape tape;

    real first = 0, last = 0;
    for (int it = 0; it <= 40; ++it) {
      tape.clear();
      grad.fill(0);
      Var err = simulate(tape, tape.param(v0, grad), gravity, target);
      last = total(err);
      if (it == 0) first = last;
      tape.backward(err, seed.data());
      if (it % 10 == 0)
        std::printf("step %2d  loss %.6f  v0 = (%.4f, %.4f)\n", it, double(last), double(v0[0]), double(v0[1]));
      for (int k = 0; k < 2; ++k) v0[k] -= lr * grad[k];
    }

    // Inference with the learned launch velocity: no backward is recorded.
    {
      pony::NoGradGuard no_grad;
      tape.clear();
      last = total(simulate(tape, tape.param(v0, grad), gravity, target));
    }
    std::printf("simulator_example (%s): loss %.6f -> %.6f, %zu nodes per throw\n",
                sizeof(real) == sizeof(double) ? "double" : "float", double(first), double(last), tape.size());
    if (!(last < first)) {
      std::fprintf(stderr, "simulator_example: the loss did not decrease\n");
      return 1;
    }
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "simulator_example: %s\n", e.what());
    return 1;
  }
}
