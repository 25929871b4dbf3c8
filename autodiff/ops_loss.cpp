// ops_loss.cpp: implementation of ops_loss.h (to be written).
#include "autodiff/ops_loss.h"
