// ops_shape.cpp: implementation of ops_shape.h (to be written).
#include "autodiff/ops_shape.h"
