// ops_geometry.cpp: implementation of ops_geometry.h (to be written).
#include "autodiff/ops_geometry.h"
