// all_cases.cpp: register_autodiff_cases, the union of every autodiff case family.
#include "autodiff/cases/cases.h"

PONY_NS_BEGIN

void register_autodiff_cases(GradcheckRegistry& r) {
  register_elementwise_cases(r);
}

PONY_NS_END
