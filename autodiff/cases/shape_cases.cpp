// shape_cases.cpp: gradient checks of the shape ops (to be written).
#include "autodiff/cases/cases.h"

PONY_NS_BEGIN

void register_shape_cases(GradcheckRegistry& r) { (void)r; }

PONY_NS_END
