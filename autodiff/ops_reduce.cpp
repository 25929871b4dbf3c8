// ops_reduce.cpp: implementation of ops_reduce.h (to be written).
#include "autodiff/ops_reduce.h"
