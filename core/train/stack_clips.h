// stack_clips.h: B clips of core/data's loader -> the model's FrameBatch (model_types.h).
//
// Clip maps are [T,S,S,C] float vectors; the batch stacks them sequence-major, so frame t of clip
// b is row n = b*T + t of every [N,H,W,C] tensor. Features are stacked only when every clip has
// them (otherwise FrameBatch::feat stays empty and the feature loss is skipped). Tokens are left
// empty: a DINO encoder fills them from its cache.
#pragma once
#include <vector>

#include "core/data/clip_loader.h"
#include "core/model/model_types.h"

namespace pony::train {

// Throws pony::Error naming the clip (sequence and first frame) whose T, S or map sizes differ
// from the first clip's.
FrameBatch stack_clips(const std::vector<data::Clip>& clips);

}  // namespace pony::train
