// stack_clips.cpp: see stack_clips.h.
#include "core/train/stack_clips.h"

#include <algorithm>
#include <string>

#include "autodiff/error.h"

namespace pony::train {

namespace {

std::string clip_name(const data::Clip& c) {
  return "clip of sequence '" + c.sequence + "' from frame " + std::to_string(c.first_frame);
}

// Copies one map of every clip into `out` (numel = B * per_clip).
Tensor stack_map(const std::vector<data::Clip>& clips, std::vector<float> data::Clip::*map, const Shape& shape,
                 size_t per_clip, const char* what) {
  Tensor out(shape);
  for (size_t b = 0; b < clips.size(); ++b) {
    const std::vector<float>& v = clips[b].*map;
    PONY_CHECK(v.size() == per_clip, "stack_clips: ", clip_name(clips[b]), ": ", what, " has ", v.size(),
               " values, expected ", per_clip);
    std::copy(v.begin(), v.end(), out.data() + b * per_clip);
  }
  return out;
}

}  // namespace

FrameBatch stack_clips(const std::vector<data::Clip>& clips) {
  PONY_CHECK(!clips.empty(), "stack_clips: no clips");
  const int T = clips[0].frames, S = clips[0].size;
  PONY_CHECK(T > 0 && S > 0, "stack_clips: ", clip_name(clips[0]), " has T = ", T, ", S = ", S);
  for (const auto& c : clips)
    PONY_CHECK(c.frames == T && c.size == S, "stack_clips: ", clip_name(c), " has T = ", c.frames, ", S = ", c.size,
               ", the first clip T = ", T, ", S = ", S);
  FrameBatch b;
  b.B = int(clips.size()), b.T = T, b.H = S, b.W = S;
  const int64_t N = b.frames();
  const size_t pixels = size_t(T) * size_t(S) * size_t(S);
  b.rgb = stack_map(clips, &data::Clip::rgb, Shape{N, S, S, 3}, pixels * 3, "rgb");
  b.mask = stack_map(clips, &data::Clip::mask, Shape{N, S, S}, pixels, "mask");
  b.dt = stack_map(clips, &data::Clip::dt, Shape{N, S, S, 2}, pixels * 2, "dt");
  b.valid = stack_map(clips, &data::Clip::valid, Shape{N, S, S}, pixels, "valid");
  const bool all_feat = std::all_of(clips.begin(), clips.end(), [](const data::Clip& c) { return !c.feat.empty(); });
  if (all_feat) b.feat = stack_map(clips, &data::Clip::feat, Shape{N, S, S, 16}, pixels * 16, "feat");
  return b;
}

}  // namespace pony::train
