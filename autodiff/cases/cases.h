// cases.h: the gradient-check cases of the autodiff ops, grouped by file. Double builds only.
// Each register_* appends its cases to the registry that `pony gradcheck` runs.
#pragma once
#include <functional>
#include <string>

#include "autodiff/gradcheck.h"

PONY_NS_BEGIN

void register_elementwise_cases(GradcheckRegistry& r);
void register_reduce_cases(GradcheckRegistry& r);
void register_linalg_cases(GradcheckRegistry& r);
void register_shape_cases(GradcheckRegistry& r);
void register_nnops_cases(GradcheckRegistry& r);
void register_loss_cases(GradcheckRegistry& r);
void register_geometry_cases(GradcheckRegistry& r);
void register_dual_cases(GradcheckRegistry& r);
void register_autodiff_cases(GradcheckRegistry& r);  // all of the above

// Helpers for writing cases: random inputs from a seed derived from the case name.
Tensor case_randn(const std::string& name, int index, const Shape& shape, double stddev = 1.0);
Tensor case_uniform(const std::string& name, int index, const Shape& shape, double lo, double hi);

PONY_NS_END
