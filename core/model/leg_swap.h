// leg_swap.h: the leg-swap hypotheses (ours, not the reference's; articulation.leg_swap).
//
// Why: the features a bone samples cannot tell a left leg from a right one, and in a side view the
// two legs of a pair cover the same pixels, so the mask loss has two minima (either leg forward)
// and, averaged over frames, its anti-phase gradient cancels: a network that predicts a pair's
// legs alike sits on that saddle (docs/accept_cpu_horse.md, session 11). With the hypotheses, each
// frame is posed with whichever of the four assignments of its predicted pair poses to the legs
// (front pair swapped or not, hind pair swapped or not) best explains its mask, as the viewpoint's
// hypotheses do for the azimuth. The network then only has to predict how far apart a pair's legs
// are, with a sign convention of its own, and every frame's gradient pushes the same way.
//
// A swap of a pair: each leg takes the other leg's angles mirrored through the body's x = 0 plane,
// (x, y, z) -> (x, -y, -z) (for the rest frames of render/skinning.h a mirror keeps the rotation
// about a bone's `right` axis and negates the other two). Pairs: the front legs are quadrants 0
// and 3, the hind legs 1 and 2 (render/skeleton.h); body bones are never touched.
// The choice is made without gradient, on the soft silhouettes (mask L2 over the valid pixels,
// the "mask" term of the losses); a tie keeps the network's own assignment. Only the network's
// angles are swapped: stage 2's teacher angles (stage2_model.h) and angles supplied through
// shape_forward's `articulate` are used as they are.
// Shapes: angles [N,20,3]; choice [N,2] of {0,1} (front swapped, hind swapped).
#pragma once
#include <span>

#include "core/config/run_config.h"
#include "core/model/model_types.h"
#include "core/model/posing.h"
#include "render/camera.h"

PONY_NS_BEGIN

// The angles with each frame's chosen pairs swapped; the gradient flows to `angles` through the
// permutation and the signs. A choice of all zeros returns `angles` itself.
Var swap_leg_pairs(Var angles, const Tensor& choice);

// The assignment of the four whose soft silhouette is closest to each frame's mask (argmin of the
// mask L2; the lowest-numbered hypothesis on ties, so the network's own first). instance [N,V,3]
// are the unposed instance meshes the posing state was estimated on; w2c [N,4,4]; the batch gives
// mask and valid [N,S,S] at the render size. No gradient; the tape is not touched.
Tensor choose_leg_swaps(const Tensor& angles, const Tensor& instance, const PosingState& state,
                        std::span<const int32_t> faces, const Tensor& w2c, const Perspective& perspective,
                        const FrameBatch& batch, const config::RenderConfig& render);

PONY_NS_END
