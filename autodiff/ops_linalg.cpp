// ops_linalg.cpp: implementation of ops_linalg.h (to be written).
#include "autodiff/ops_linalg.h"
