// fused_math.h: exp and erf as the fused ops use them (softmax rows, GELU and its derivative),
// written so that the compiler vectorises the loops calling them; std::exp / std::erf run one
// element at a time. Double builds (gradient checks) use the std functions.
//
// exp_nonpositive(x), x <= 0: Cody-Waite reduction and Cephes' expf polynomial, within 1.5 ulp
// on [-87, 0]; below -87 (and for -inf, a masked score) exactly 0.
// erf_fast(x): |x| < 1: x * P(x^2), degree 6; 1 <= |x| <= 4: 1 - exp(-x^2) * Q(x), degree 11 in
// (|x| - 2.5) / 1.5, a polynomial fit of erfc(x) exp(x^2) made for this file (least squares on
// Chebyshev points, relative error 1e-9 in exact arithmetic); |x| > 4 gives +-1 (erf rounds to 1
// there in float). Within 1.4e-7 of erf everywhere (about 2 ulp), against 5e-8 for libm's erff.
#pragma once
#include <bit>
#include <cmath>
#include <cstdint>

#include "autodiff/scalar.h"

PONY_NS_BEGIN

inline real exp_nonpositive(real x) {
  if constexpr (sizeof(real) == sizeof(float)) {
    const float xc = x < -87.f ? -87.f : x;
    const float k = (xc * 1.44269504f + 12582912.f) - 12582912.f;  // round(x / ln 2)
    const float r = (xc - k * 0.693359375f) + k * 2.12194440e-4f;  // x - k ln 2 in two parts
    float p = 1.9875691500e-4f;
    p = p * r + 1.3981999507e-3f;
    p = p * r + 8.3334519073e-3f;
    p = p * r + 4.1665795894e-2f;
    p = p * r + 1.6666665459e-1f;
    p = p * r + 5.0000001201e-1f;
    p = p * r * r + r + 1.f;
    const float scale = std::bit_cast<float>((static_cast<int32_t>(k) + 127) << 23);  // 2^k
    return x < -87.f ? 0.f : p * scale;
  } else {
    return std::exp(x);
  }
}

inline real erf_fast(real x) {
  if constexpr (sizeof(real) == sizeof(float)) {
    const float ax = std::fabs(x);
    const float a = ax < 4.f ? ax : 4.f;  // a ternary, not fmin (a libm call that blocks vectorisation)
    const float u = a * a;
    float p = 7.898139211416198e-05f;
    p = p * u - 0.0008024335336677687f;
    p = p * u + 0.005190051766690749f;
    p = p * u - 0.026854807774730056f;
    p = p * u + 0.11283612415477172f;
    p = p * u - 0.37612628842900714f;
    p = p * u + 1.1283791665102918f;
    const float small = a * p;
    const float t = (a - 2.5f) * (1.f / 1.5f);
    float q = -3.31793109278412e-05f;
    q = q * t + 9.565894815174246e-05f;
    q = q * t - 0.00015413162835022404f;
    q = q * t + 0.0003697130142482862f;
    q = q * t - 0.0010070917932095706f;
    q = q * t + 0.0024242930541302048f;
    q = q * t - 0.0055716330019988545f;
    q = q * t + 0.012484594123922109f;
    q = q * t - 0.02700497728419515f;
    q = q * t + 0.05611089032501012f;
    q = q * t - 0.11152104077211307f;
    q = q * t + 0.21080635884138296f;
    const float large = 1.f - exp_nonpositive(-u) * q;
    return std::copysign(a < 1.f ? small : large, x);
  } else {
    return std::erf(x);
  }
}

PONY_NS_END
