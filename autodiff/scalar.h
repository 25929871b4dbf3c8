// scalar.h: the library's scalar type and the namespace that carries it.
//
// The whole library is compiled twice from the same sources: once with float (the normal build,
// namespace pony::f32) and once with double (PONY_DOUBLE, namespace pony::f64) for gradient checks.
// Both live in an inline namespace, so user code writes pony::Tensor and gets the variant its
// target links; the two variants can sit in one executable without clashing symbols.
#pragma once

#ifdef PONY_DOUBLE
#define PONY_SCALAR_NS f64
#else
#define PONY_SCALAR_NS f32
#endif

#define PONY_NS_BEGIN namespace pony { inline namespace PONY_SCALAR_NS {
#define PONY_NS_END } }

PONY_NS_BEGIN
#ifdef PONY_DOUBLE
using real = double;
#else
using real = float;
#endif
PONY_NS_END
