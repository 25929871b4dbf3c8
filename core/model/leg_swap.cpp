// leg_swap.cpp: the leg-swap hypotheses (see leg_swap.h).
#include "core/model/leg_swap.h"

#include "autodiff/ops.h"
#include "core/model/losses.h"
#include "render/silhouette.h"
#include "render/skinning.h"

PONY_NS_BEGIN

namespace {

// The quadrant on the other side of the body: front 0 <-> 3, hind 1 <-> 2.
int partner(int quadrant) { return 3 - quadrant; }
bool is_front(int quadrant) { return quadrant == 0 || quadrant == 3; }

// Every leg's angles moved to its partner's bones and mirrored; body bones as they are.
Var mirrored_swap(Var angles) {
  Tensor idx(Shape{kNumBones});
  Tensor sign(Shape{1, kNumBones, 3});
  for (int b = 0; b < kNumBones; ++b) {
    idx[b] = real(b);
    for (int a = 0; a < 3; ++a) sign[b * 3 + a] = 1;
  }
  for (int q = 0; q < 4; ++q)
    for (int k = 0; k < 3; ++k) {
      const int b = leg_bone(q, k);
      idx[b] = real(leg_bone(partner(q), k));
      sign[b * 3 + 1] = sign[b * 3 + 2] = -1;  // (x, y, z) -> (x, -y, -z)
    }
  Tape& t = *angles.tape;
  return mul(index_select(angles, 1, t.constant(idx)), t.constant(sign));
}

}  // namespace

Var swap_leg_pairs(Var angles, const Tensor& choice) {
  PONY_CHECK(angles.valid() && angles.ndim() == 3 && angles.shape()[1] == kNumBones && angles.shape()[2] == 3,
             "swap_leg_pairs: angles ", angles.valid() ? angles.shape().str() : std::string("(empty)"),
             ", expected [N,", kNumBones, ",3]");
  const int64_t N = angles.shape()[0];
  PONY_CHECK(choice.shape() == Shape({N, 2}), "swap_leg_pairs: choice ", choice.shape().str(), ", expected [", N,
             ",2] (front, hind)");
  Tensor take(Shape{N, kNumBones, 1});  // 1 where the bone takes its partner's mirrored angles
  Tensor keep(Shape{N, kNumBones, 1});  // 1 - take
  bool any = false;
  for (int64_t n = 0; n < N; ++n)
    for (int q = 0; q < 4; ++q) {
      const real c = choice[n * 2 + (is_front(q) ? 0 : 1)];
      PONY_CHECK(c == 0 || c == 1, "swap_leg_pairs: choice[", n, "] holds ", c, ", expected 0 or 1");
      for (int k = 0; k < 3; ++k) take[n * kNumBones + leg_bone(q, k)] = c;
      any = any || c != 0;
    }
  if (!any) return angles;
  for (int64_t i = 0; i < keep.numel(); ++i) keep[i] = 1 - take[i];
  // keep angles + take swapped: bit-exact either way, as one factor is 1 and the other 0.
  Tape& t = *angles.tape;
  return add(mul(angles, t.constant(keep)), mul(mirrored_swap(angles), t.constant(take)));
}

Tensor choose_leg_swaps(const Tensor& angles, const Tensor& instance, const PosingState& state,
                        std::span<const int32_t> faces, const Tensor& w2c, const Perspective& perspective,
                        const FrameBatch& batch, const config::RenderConfig& render) {
  const int64_t N = angles.ndim() == 3 ? angles.shape()[0] : 0;
  const int S = render.image_size;
  PONY_CHECK(N == batch.frames() && batch.mask.shape() == Shape({N, S, S}) && batch.valid.shape() == Shape({N, S, S}),
             "choose_leg_swaps: angles ", angles.shape().str(), ", mask ", batch.mask.shape().str(), " and valid ",
             batch.valid.shape().str(), ", expected [N,20,3] and [N,", S, ",", S, "] with N = ", batch.frames());
  NoGradGuard no_grad;
  Tape tape;
  const Var a = tape.constant(angles), rest = tape.constant(instance);
  const Var mvp = camera_mvp(tape.constant(w2c), perspective);
  const Tensor gt = binary_mask(batch.mask);
  Tensor best(Shape{N}), choice(Shape{N, 2});
  for (int h = 0; h < 4; ++h) {
    Tensor c(Shape{N, 2});
    for (int64_t n = 0; n < N; ++n) c[n * 2] = real(h & 1), c[n * 2 + 1] = real(h >> 1);
    const Var posed = linear_blend_skinning(swap_leg_pairs(a, c), rest, state.weights, state.rest);
    const Var mask = soft_silhouette(project_vertices(posed, mvp), faces,
                                     SilhouetteOptions{S, S, render.soft_sigma, 1e-3, RasterBackend::kAuto});
    const Tensor loss = mask_l2_per_frame(mask, batch.valid, gt).value();
    for (int64_t n = 0; n < N; ++n)
      if (h == 0 || loss[n] < best[n]) {
        best[n] = loss[n];
        choice[n * 2] = c[n * 2], choice[n * 2 + 1] = c[n * 2 + 1];
      }
  }
  return choice;
}

PONY_NS_END
