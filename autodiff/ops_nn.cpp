// ops_nn.cpp: implementation of ops_nn.h (to be written).
#include "autodiff/ops_nn.h"
