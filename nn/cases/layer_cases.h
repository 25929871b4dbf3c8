// layer_cases.h: the gradient-check cases of the nn layers (fused ops and modules). Double
// builds only; `pony gradcheck` runs them once register_nn_cases is called next to
// register_autodiff_cases. All names start with "nn/".
#pragma once
#include "autodiff/gradcheck.h"

PONY_NS_BEGIN

void register_nn_cases(GradcheckRegistry& r);

PONY_NS_END
