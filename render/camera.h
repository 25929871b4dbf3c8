// camera.h: the reference's pinhole camera (REFERENCE.md section 5) as tape ops, batched over views.
//
// Conventions: world-to-camera w2c [N,4,4] maps world points to a camera that looks down -z
// (OpenGL); the perspective matrix is OpenGL's with the y row negated, so NDC y = -1 is the top
// image row and image y points down. clip = P * w2c * [p; 1]; NDC = clip.xyz / clip.w; pixel
// (col i, row j) of a W x H image has its centre at NDC ((2i+1)/W - 1, (2j+1)/H - 1).
// Shapes: N views, V vertices. Vertices are [V,3] (one mesh seen by every view) or [N,V,3]
// (one posed mesh per view); clip coordinates are [N,V,4].
#pragma once
#include "autodiff/tape.h"

PONY_NS_BEGIN

struct Perspective {
  double fov_y_deg = 25;  // vertical field of view
  double aspect = 1;      // width / height
  double near = 0.1;
  double far = 1000;
};

// The 4x4 projection matrix (row-major) with the negated y row.
Tensor perspective_matrix(const Perspective& p);

// w2c [N,4,4] from rotation R [N,3,3] and translation t [N,3]: [[R, t], [0, 0, 0, 1]].
Var w2c_from_rt(Var rotation, Var translation);

// mvp = P * w2c: [N,4,4] -> [N,4,4] (P is a constant).
Var camera_mvp(Var w2c, const Perspective& p);

// clip = mvp * [v; 1]: vertices [V,3] or [N,V,3], mvp [N,4,4] -> [N,V,4].
Var project_vertices(Var vertices, Var mvp);

// NDC coordinate of a pixel centre along an axis of `size` pixels.
inline double pixel_center_ndc(int index, int size) { return (2.0 * index + 1.0) / size - 1.0; }

PONY_NS_END
