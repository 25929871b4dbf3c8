// cases.h: gradient-check cases of the render ops (camera, rasterize, interpolate, soft
// silhouette, deferred shading). Double builds only (pony_render_cases links pony_render_f64).
#pragma once
#include "autodiff/gradcheck.h"

PONY_NS_BEGIN

void register_render_cases(GradcheckRegistry& r);
// antialias and the MSAA resampling ops (render/cases/antialias_cases.cpp); called by the above.
void register_antialias_cases(GradcheckRegistry& r);

PONY_NS_END
