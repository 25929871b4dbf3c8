// shading.h: normals and the reference's diffuse light model with two-sided normals
// (REFERENCE.md sections 3 and 8), for deferred shading over a list of covered pixels.
//
// Shapes: vertices [V,3] or [N,V,3]; faces [F,3] int32; per-pixel inputs [P,3] in the order of a
// PixelList (render/interpolate.h), whose view of each row selects the per-view inputs.
#pragma once
#include <cstdint>
#include <span>

#include "autodiff/tape.h"
#include "render/interpolate.h"

PONY_NS_BEGIN

// Unit geometric normals (v1 - v0) x (v2 - v0) / |.|: [F,3] or [N,F,3].
Var face_normals(Var vertices, std::span<const int32_t> faces);
// Unit smooth normals, normalize(sum of the incident faces' area-weighted normals): [V,3] or [N,V,3].
// Accumulated in face order per vertex: the same bits run to run.
Var vertex_normals(Var vertices, std::span<const int32_t> faces);

// Diffuse shading per covered pixel, for positions pos [P,3] (world), geometric normals n_geom
// [P,3] and interpolated smooth normals n_smooth [P,3] (both world, normalised inside), camera
// positions campos [N,3], world-to-camera rotations rotation [N,3,3] and lights light [N,5] =
// (direction xyz in camera space, unit; ambient ka; diffuse kd):
//   v = normalize(campos - pos); if <v, n_geom> < 0 both normals flip (two-sided);
//   t = clamp(<v, n_smooth> / 0.1, 0, 1); n = normalize(R lerp(n_geom, n_smooth, t));
//   shading = ka + kd * max(0, <dir, n>)                      -> [P,1]
// Gradients flow to every input (the flip is piecewise constant).
Var shade_diffuse(Var pos, Var n_geom, Var n_smooth, Var campos, Var rotation, Var light, const PixelList& pixels);

PONY_NS_END
