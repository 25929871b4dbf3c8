// all_cases.cpp: register_autodiff_cases, the union of every autodiff case family.
#include "autodiff/cases/cases.h"

PONY_NS_BEGIN

void register_autodiff_cases(GradcheckRegistry& r) {
  register_elementwise_cases(r);
  register_reduce_cases(r);
  register_loss_cases(r);
  register_linalg_cases(r);
  register_shape_cases(r);
  register_nnops_cases(r);
  register_geometry_cases(r);
  register_dual_cases(r);
}

PONY_NS_END
