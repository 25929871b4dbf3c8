// viewpoint.h: the reference's multi-hypothesis rigid pose ("quadlookat", REFERENCE.md section 5)
// from the pose head's 19 raw values per frame, as tape ops.
//
// raw [N,19]: indices 4k..4k+3 = [logit_k, fx_k, fy_k, fz_k] for hypotheses k = 0..3, 16..18 the
// translation. Hypothesis k looks along f_k = normalize(s_k * softplus_beta(fx, fz)) with y forced
// to 0 (yaw only) and the orthant signs s_k = (+,+), (-,+), (-,-), (+,-) on (x, z), so each covers one
// azimuth quadrant; beta = ln 2 / 0.5 makes a zero input give 0.5. The camera rotation is the
// transpose of look_at_rotation(f, (0,1,0)); w2c = [R | t + (0, 0, -distance)], with
// t = tanh(raw_t) * limit * tan(fov/2) * distance.
// Probabilities p = softmax(-logit / tau), tau = 1 / clip(iter / scale / rot_temp_scalar, 1, 100),
// blended with uniform as w/4 + (1 - w) p, w = clip(1 - (iter - u) / u, 0, 1) for u = uniform_until.
// The selected hypothesis is argmax p (the paper's and the code's choice for Ponymation; always at
// test time). MagicPony's pretraining (rand_campos) instead explores: with a generator, a fraction
// clip((iter - best_start) / best_ramp, 0, best_cap) of the frames takes argmax and the rest a
// hypothesis spread evenly over the batch (a random permutation of n mod 4), so that every
// hypothesis' logit learns the error it would give before argmax settles on one.
#pragma once
#include <cstdint>
#include <vector>

#include "autodiff/tape.h"

PONY_NS_BEGIN

struct ViewpointOptions {
  double camera_distance = 10;
  double fov_y_deg = 25;
  double translation_limit[3] = {0.2, 0.2, 0.5};
  double rot_temp_scalar = 2;
  int64_t temperature_scale = 1000;
  int64_t uniform_until = 2000;
  int64_t best_start = 6000;  // exploring selection (with a generator): argmax fraction ramps from here
  int64_t best_ramp = 2000;
  double best_cap = 0.8;
};

struct Viewpoint {
  Var w2c;                     // [N,4,4] of the selected hypothesis
  Var forward;                 // [N,4,3] unit forward vectors of every hypothesis
  Var translation;             // [N,3] (before the distance offset)
  Var logits;                  // [N,4]
  Var selected_logit;          // [N]
  Var pose6;                   // [N,6]: selected forward and translation (campose_smooth)
  Tensor probabilities;        // [N,4], detached (they re-weight losses, no gradient)
  std::vector<int32_t> selected;  // [N]
  int64_t explored = 0;           // frames whose hypothesis was drawn at random rather than argmax

  // [N]: each frame's probability of its selected hypothesis (re-weights the reconstruction losses).
  Tensor selected_probabilities() const;
};

// Hypothesis probabilities at training iteration `iter` (detached): logits [N,4] -> [N,4].
Tensor hypothesis_probabilities(const Tensor& logits, int64_t iter, const ViewpointOptions& options);
// Where the exploring selection draws from: the run's generator, and this batch's frames' place in
// the whole batch (data-parallel ranks each hold a slice; they draw the same permutation of `total`
// frames and take theirs, so the selection does not depend on the sharding). total 0: the batch.
struct HypothesisDraw {
  Rng* rng = nullptr;  // none: argmax (stage 1, inference)
  int64_t offset = 0, total = 0;
};
// The viewpoint of each frame; `iter` drives the temperature and the uniform blend. With a
// generator in `draw` (pretraining), hypotheses are selected MagicPony's way; without, by argmax.
Viewpoint predict_viewpoint(Var raw, int64_t iter, const ViewpointOptions& options, const HypothesisDraw& draw = {});
// Which hypothesis each frame uses: argmax of p [N,4], or MagicPony's exploring mix when `draw`
// has a generator. `explored` (optional) counts the frames that did not take argmax.
std::vector<int32_t> select_hypotheses(const Tensor& probabilities, int64_t iter, const ViewpointOptions& options,
                                       const HypothesisDraw& draw, int64_t* explored = nullptr);
// The pose of the horizontally mirrored image, for a bilaterally symmetric (x -> -x) animal:
// raw [N,19] -> [N,19] with hypotheses 0 <-> 1 and 2 <-> 3 swapped (their orthants differ only in
// the sign of x, so the same raw values give the forward vector with x negated) and the x
// translation negated (tanh is odd). The w2c it gives is S w2c S, S = diag(-1, 1, 1, 1), which
// renders the mirrored image of a symmetric mesh. An involution; linear.
Var mirror_pose_raw(Var raw);
// L_hyp = mean over frames of (selected_logit - target)^2, target [N] detached.
Var hypothesis_loss(const Viewpoint& viewpoint, const Tensor& target);

PONY_NS_END
