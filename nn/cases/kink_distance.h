// kink_distance.h: how close a recorded graph's kinked ops (ReLU, leaky ReLU, |x|, step, and the
// fused linear_act with a ReLU-type activation) come to their kinks, so that gradient-check cases
// can redraw inputs until no finite-difference step crosses one. Double builds only.
#pragma once
#include "autodiff/tape.h"

PONY_NS_BEGIN

struct KinkScan {
  bool abs = true;                 // include |x| (off where |x| only feeds values without gradient)
  bool step = true;                // include step (the ReLU tangents of forward-mode code)
  bool leaky_relu = true;
  bool only_requires_grad = false; // skip nodes that carry no gradient
};

// The smallest |pre-activation| over the scanned nodes of `t` (infinity when there are none).
double kink_distance(const Tape& t, const KinkScan& scan = {});

PONY_NS_END
