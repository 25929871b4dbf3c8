// skinning_kernels.h: the scalar kernels of bone transforms and linear blend skinning
// (REFERENCE.md section 6.2), templated on the scalar so that the tests can run them on
// forward-mode dual numbers (ceres::Jet) as an exact second oracle beside finite differences.
// The tape ops in skinning.cpp instantiate them with `real`.
//
// Conventions: 3x3 matrices row-major; a 3x4 affine [R | t] row-major (12 values, row r is
// R[r][0..2], t[r]). A bone's rest frame M = [Rm | P] has Rm's columns (right, up, fwd) and P the
// bone's start joint; the rest record of a bone is Rm (9 values) then P (3 values).
// Euler angles (a, b, c) in XYZ convention: R = Rx(a) Ry(b) Rz(c) (PyTorch3D "XYZ").
// Bone j's world transform is T_j = T_parent(j) * G_j with G_j = M_j Rot_j M_j^-1, so along the
// chain root..j the local rotation acts first; roots have T = G.
#pragma once
#include <cmath>
#include <cstdint>

#include "autodiff/scalar.h"

PONY_NS_BEGIN

namespace skin {

template <class T>
void euler_xyz_matrix(const T* ang, T* R) {
  using std::cos;
  using std::sin;
  const T ca = cos(ang[0]), sa = sin(ang[0]), cb = cos(ang[1]), sb = sin(ang[1]), cc = cos(ang[2]), sc = sin(ang[2]);
  // Rx(a) Ry(b) Rz(c), expanded.
  R[0] = cb * cc;
  R[1] = -cb * sc;
  R[2] = sb;
  R[3] = ca * sc + sa * sb * cc;
  R[4] = ca * cc - sa * sb * sc;
  R[5] = -sa * cb;
  R[6] = sa * sc - ca * sb * cc;
  R[7] = sa * cc + ca * sb * sc;
  R[8] = ca * cb;
}

// G = M Rot M^-1 as a 3x4 affine: Q = Rm Rot Rm^T, t = P - Q P. rest = Rm (9) then P (3).
template <class T, class S>
void bone_local(const S* rest, const T* Rot, T* G) {
  const S* Rm = rest;
  const S* P = rest + 9;
  T tmp[9];  // Rot Rm^T
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) tmp[3 * r + c] = Rot[3 * r] * Rm[3 * c] + Rot[3 * r + 1] * Rm[3 * c + 1] + Rot[3 * r + 2] * Rm[3 * c + 2];
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) G[4 * r + c] = Rm[3 * r] * tmp[c] + Rm[3 * r + 1] * tmp[3 + c] + Rm[3 * r + 2] * tmp[6 + c];
  }
  for (int r = 0; r < 3; ++r) G[4 * r + 3] = P[r] - (G[4 * r] * P[0] + G[4 * r + 1] * P[1] + G[4 * r + 2] * P[2]);
}

// C = A * B for 3x4 affines.
template <class T>
void compose_affine(const T* A, const T* B, T* C) {
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 4; ++c)
      C[4 * r + c] = A[4 * r] * B[c] + A[4 * r + 1] * B[4 + c] + A[4 * r + 2] * B[8 + c];
    C[4 * r + 3] += A[4 * r + 3];
  }
}

// World transforms of J bones: angles [J*3], rest [J*12], parent [J] (-1: root), order [J] (a
// permutation with parents before children) -> out [J*12].
template <class T, class S>
void bone_world_transforms(const T* angles, const S* rest, const int32_t* parent, const int32_t* order, int J, T* out) {
  for (int k = 0; k < J; ++k) {
    const int j = order[k];
    T Rot[9], G[12];
    euler_xyz_matrix(angles + 3 * j, Rot);
    bone_local(rest + 12 * j, Rot, G);
    if (parent[j] < 0) {
      for (int i = 0; i < 12; ++i) out[12 * j + i] = G[i];
    } else {
      compose_affine(out + 12 * parent[j], G, out + 12 * j);
    }
  }
}

// Posed vertex: (sum_j w_j T_j) applied to v (homogeneous). The blended affine is written to
// `blended` when given.
template <class T, class S>
void skin_vertex(const T* transforms, const S* w, int J, const T* v, T* out, T* blended = nullptr) {
  T A[12];  // local, so the accumulation stays in registers
  for (int i = 0; i < 12; ++i) A[i] = T(0);
  for (int j = 0; j < J; ++j) {
    const S wj = w[j];
    for (int i = 0; i < 12; ++i) A[i] += wj * transforms[12 * j + i];
  }
  for (int r = 0; r < 3; ++r) out[r] = A[4 * r] * v[0] + A[4 * r + 1] * v[1] + A[4 * r + 2] * v[2] + A[4 * r + 3];
  if (blended)
    for (int i = 0; i < 12; ++i) blended[i] = A[i];
}

}  // namespace skin

PONY_NS_END
