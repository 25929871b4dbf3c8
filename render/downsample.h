// downsample.h: the resampling steps of the supersampling (MSAA) path of REFERENCE.md section 8,
// as tape ops with their backward.
//
// With spp > 1 the raster buffer is rendered at (H s, W s); it is nearest-downsampled to (H, W)
// for shading (PyTorch nearest: output pixel (y, x) is input (y s, x s), the top-left sub-sample
// of its block, covered or not), the shaded buffers are nearest-upsampled back to (H s, W s) for
// compositing and antialias, and an s x s average pool brings the result to (H, W).
// Shapes: [N,H,W,C] or [N,H,W] (one channel); factor s >= 1; the fine size must be H s x W s.
// Backward: downsample scatters into the top-left sub-samples, upsample sums each block, the
// pool spreads g / s^2 over its block; every input element is written by one thread, in a fixed
// order: the same bits run to run. Gradients through a downsampled rast reach rasterize's
// backward at the chosen sub-samples (its face-id channel's gradient is ignored there).
#pragma once
#include "autodiff/tape.h"

PONY_NS_BEGIN

// [N, H s, W s, C] -> [N, H, W, C]; H s and W s must be divisible by s.
Var downsample_nearest(Var fine, int factor);
// [N, H, W, C] -> [N, H s, W s, C].
Var upsample_nearest(Var coarse, int factor);
// [N, H s, W s, C] -> [N, H, W, C], the mean of each s x s block.
Var avg_pool(Var fine, int factor);

PONY_NS_END
