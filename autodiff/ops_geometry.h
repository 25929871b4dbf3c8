// ops_geometry.h: small vector and rotation ops over the last dim(s). Batch dims are leading.
#pragma once
#include "autodiff/tape.h"

PONY_NS_BEGIN

// dot(a, b) over the last dim: [..., n] x [..., n] -> [...] (keepdim: [..., 1]).
Var dot(Var a, Var b, bool keepdim = false);
// cross(a, b): [..., 3] x [..., 3] -> [..., 3].
Var cross(Var a, Var b);
// normalize(a): a / max(||a||, eps) over the last dim (torch.nn.functional.normalize).
Var normalize(Var a, real eps = real(1e-12));
// Euler angles [..., 3] (radians a, b, c) in the reference's XYZ convention -> rotation matrices
// [..., 3, 3]: R = Rx(a) * Ry(b) * Rz(c) (PyTorch3D's euler_angles_to_matrix(angles, "XYZ")).
Var euler_xyz_to_matrix(Var angles);
// Unit quaternions [..., 4] in (w, x, y, z) order -> rotation matrices [..., 3, 3].
// The input is normalised inside the op (so the gradient is that of q / |q|).
Var quaternion_to_matrix(Var q);
// look_at_rotation(forward [..., 3], up [..., 3]) -> [..., 3, 3], the reference's "lookat":
// f = normalize(forward), r = normalize(up x f), u' = normalize(f x r); rows are [r; u'; f].
// (The camera rotation of REFERENCE.md section 5 is the transpose.) up broadcasts over batch dims.
Var look_at_rotation(Var forward, Var up);

PONY_NS_END
