// silhouette_simd.h: hand-vectorised C++ soft silhouette (the RasterBackend::kCpuSimd path), the
// same op as silhouette.cl / silhouette_fwd_cpu with the same arguments and outputs.
//
// One 64-byte vector (16 floats or 8 doubles) covers a block of pixels of a 16x16 tile: NL x 1,
// NL/2 x 2 or NL/4 x 4 (columns x rows), chosen per bin entry to need the fewest blocks for the
// face's box (faces are a few pixels wide, so a row of 16 lanes would be mostly idle). Written
// with GCC vector extensions: -march=native makes them AVX-512 (or pairs of AVX2 registers, or
// scalar code), in both precisions. Float uses a polynomial exp (Cephes expf, ~2 ulp) and, with
// AVX-512, rcp14 plus a Newton step for the sigmoid's 1 / (1 + e) (~1 ulp); double uses std::exp
// per lane and a divide, so the gradient checks see exact sigmoids.
// Agreement with the reference: the same per-pixel product order (bin order) and the same
// pixel-centre coordinates; edge arithmetic fuses multiply-adds and the exp differs by ulps, so
// alpha agrees to ~5e-7 and gradients to ~1e-5 relative (raster_fwd_bwd_256 scene). Per bin entry
// the backward sums its blocks in a fixed order and the lanes in a fixed tree: the same bits run
// to run (not the reference's bits: its sums run in another order).
// Forward and backward each evaluate the geometry and the exp: recomputing costs less than
// storing per-(entry, pixel) values (~40k blocks of 16 per view).
#pragma once
#include "render/raster_cpu.h"

PONY_NS_BEGIN

// alpha, trans: [N,H,W] (trans = 1 - alpha, saved for the backward).
void silhouette_fwd_simd(const SoftKernelArgs& a, real* alpha, real* trans);
// entry_grad: [entries, 6], the NDC gradient of each bin entry's three vertices.
void silhouette_bwd_simd(const SoftKernelArgs& a, const real* grad_alpha, const real* trans, real* entry_grad);

PONY_NS_END
