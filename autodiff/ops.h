// ops.h: every autodiff op in one include.
#pragma once
#include "autodiff/ops_elementwise.h"
#include "autodiff/ops_geometry.h"
#include "autodiff/ops_linalg.h"
#include "autodiff/ops_loss.h"
#include "autodiff/ops_nn.h"
#include "autodiff/ops_reduce.h"
#include "autodiff/ops_shape.h"
