// common.cl: the `real` typedefs shared by every render kernel, chosen at program build time with
// -DREAL_IS_DOUBLE=0 or 1 (the library's float and double builds). Contraction into FMA is off so
// that the kernels round exactly like their C++ references (render/raster_cpu.cpp).
#pragma OPENCL FP_CONTRACT OFF
#if REAL_IS_DOUBLE
#pragma OPENCL EXTENSION cl_khr_fp64 : enable
typedef double real;
typedef double2 real2;
typedef double4 real4;
typedef double8 real8;
typedef double16 real16;
typedef long16 mask16;
typedef long8 mask8;
#else
typedef float real;
typedef float2 real2;
typedef float4 real4;
typedef float8 real8;
typedef float16 real16;
typedef int16 mask16;
typedef int8 mask8;
#endif

#define TILE 16
#define RASTER_FACE_REALS 16
#define FACE_INTS 8
#define SOFT_FACE_REALS 16

// Sum of the 8 lanes in a fixed pairwise order (the C++ reference uses the same order).
inline real hsum8(real8 a) {
  real4 b = a.lo + a.hi;
  real2 c = b.lo + b.hi;
  return c.x + c.y;
}

// Sum of the 16 lanes in a fixed pairwise order (the C++ reference uses the same order).
inline real hsum16(real16 v) {
  real8 a = v.lo + v.hi;
  real4 b = a.lo + a.hi;
  real2 c = b.lo + b.hi;
  return c.x + c.y;
}
