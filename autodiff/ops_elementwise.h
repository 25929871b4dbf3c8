// ops_elementwise.h: elementwise ops on Vars, each with its backward.
//
// Binary ops broadcast NumPy-style (broadcast.h); gradients of broadcast operands are summed over
// the stretched dims. Scalar overloads take a plain real (a constant).
#pragma once
#include "autodiff/tape.h"

PONY_NS_BEGIN

Var add(Var a, Var b);
Var sub(Var a, Var b);
Var mul(Var a, Var b);
Var div(Var a, Var b);
Var add(Var a, real s);
Var mul(Var a, real s);
Var rsub(real s, Var a);  // s - a

inline Var operator+(Var a, Var b) { return add(a, b); }
inline Var operator-(Var a, Var b) { return sub(a, b); }
inline Var operator*(Var a, Var b) { return mul(a, b); }
inline Var operator/(Var a, Var b) { return div(a, b); }
inline Var operator+(Var a, real s) { return add(a, s); }
inline Var operator-(Var a, real s) { return add(a, -s); }
inline Var operator*(Var a, real s) { return mul(a, s); }
inline Var operator*(real s, Var a) { return mul(a, s); }
inline Var operator/(Var a, real s) { return mul(a, real(1) / s); }
inline Var operator-(real s, Var a) { return rsub(s, a); }

Var neg(Var a);
inline Var operator-(Var a) { return neg(a); }
Var exp(Var a);
Var log(Var a);
Var sqrt(Var a);
Var rsqrt(Var a);
Var pow(Var a, real p);     // a^p; for non-integer p, a must be positive
Var abs(Var a);             // d/da at 0 taken as 0
Var square(Var a);
Var relu(Var a);            // d/da at 0 taken as 0
Var leaky_relu(Var a, real slope = real(0.01));
Var gelu(Var a);            // erf form, PyTorch's default
Var gelu_tanh(Var a);       // tanh approximation, PyTorch's approximate='tanh'
Var sigmoid(Var a);
Var tanh(Var a);
Var softplus(Var a, real beta = 1, real threshold = 20);  // PyTorch semantics: linear above threshold/beta
Var sin(Var a);
Var cos(Var a);
Var clamp(Var a, real lo, real hi);  // gradient 1 strictly inside (lo, hi), 0 outside
// Heaviside step (a > 0 ? 1 : 0): no gradient. Used for ReLU tangents (forward-mode derivatives).
Var step(Var a);
// cond ? a : b, elementwise with broadcasting of all three; cond is read as (cond != 0), no gradient.
Var where(Var cond, Var a, Var b);

PONY_NS_END
