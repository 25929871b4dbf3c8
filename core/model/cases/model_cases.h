// model_cases.h: gradient-check cases of the Ponymation model parts (core/model). Double builds only
// (pony_model_cases links pony_model_f64).
#pragma once
#include "autodiff/gradcheck.h"

PONY_NS_BEGIN

void register_model_cases(GradcheckRegistry& r);
// Each part's cases, defined in its cases/<part>_cases.cpp.
void add_shape_cases(GradcheckRegistry& r);
void add_loss_cases(GradcheckRegistry& r);
void add_image_cases(GradcheckRegistry& r);
void add_vae_cases(GradcheckRegistry& r);

PONY_NS_END
