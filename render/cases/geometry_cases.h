// geometry_cases.h: gradient-check cases of the geometry ops of render/ (DMTet interpolation,
// vertex normals, Euler angles and bone transforms, linear blend skinning, the SDF prior and its
// tangent). Double builds only (pony_render_geometry_cases links pony_render_f64).
#pragma once
#include "autodiff/gradcheck.h"

PONY_NS_BEGIN

void register_render_geometry_cases(GradcheckRegistry& r);

PONY_NS_END
