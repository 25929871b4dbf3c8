// ops_reduce.h: reductions and softmax. Axes may be negative (counted from the back).
// keepdim keeps reduced axes as size 1 (PyTorch semantics). An empty axis list reduces all axes.
#pragma once
#include <initializer_list>
#include <span>

#include "autodiff/tape.h"

PONY_NS_BEGIN

Var sum(Var a);  // all elements -> 0-dim
Var mean(Var a);
Var sum(Var a, std::initializer_list<int> axes, bool keepdim = false);
Var mean(Var a, std::initializer_list<int> axes, bool keepdim = false);
// Max over axes; the gradient goes to the first maximal element (ties broken by lowest index).
Var max(Var a, std::initializer_list<int> axes, bool keepdim = false);
Var sum(Var a, std::span<const int> axes, bool keepdim);
Var mean(Var a, std::span<const int> axes, bool keepdim);
Var max(Var a, std::span<const int> axes, bool keepdim);

// Numerically stable (max-subtracted) softmax and log-softmax along one axis.
Var softmax(Var a, int axis = -1);
Var log_softmax(Var a, int axis = -1);

PONY_NS_END
