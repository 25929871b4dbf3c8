// angle_stats.h: how much articulation sequences move, per bone group and axis: for each bone,
// the standard deviation of its angle over a sequence's frames and its mean absolute value,
// averaged over the group's bones and over the sequences; in degrees. It answers "are the
// predicted leg angles near zero?": `pony eval` reports it for the test predictions (angles),
// and `--motion` for the stage-1 reconstructions of its windows (recon_angles).
//
// Sequences are [T, 20, 3] Euler angles in radians (render/skeleton.h): body bones 0-7, then the
// four legs, three bones each, foot bone first (8 + 3q), middle (9 + 3q), top (10 + 3q, at the
// body). Axis 0 (x) is the leg's sagittal swing (REFERENCE.md section 6.3).
#pragma once
#include <array>
#include <optional>
#include <string>
#include <vector>

#include "autodiff/tensor.h"
#include "core/eval/eval_types.h"

namespace pony::eval {

struct AngleGroupStats {
  std::array<double, 3> std_deg{};       // temporal standard deviation, per axis
  std::array<double, 3> mean_abs_deg{};  // mean |angle|, per axis
};

struct AngleStats {
  AngleGroupStats body, leg_top, leg_middle, leg_foot;
  int sequences = 0, frames = 0;  // frames summed over sequences
};

// Throws pony::Error when there is no sequence, or one is not [T, 20, 3] with T >= 2 or holds
// a non-finite angle (naming the sequence).
AngleStats angle_stats(const std::vector<Tensor>& sequences);

// The same over per-frame predictions, one sequence per sequence name (frames in frame order);
// nullopt when a prediction has no angles (articulation off) or no sequence has two frames.
// Sequences of one frame are left out. Throws pony::Error as angle_stats, or naming the frame
// whose angles are not 20 x 3.
std::optional<AngleStats> prediction_angle_stats(const std::vector<FramePrediction>& predictions);

// {"body", "leg_top", "leg_middle", "leg_foot": {"std_deg": [x, y, z], "mean_abs_deg": [...]},
// "sequences", "frames"} as JSON text (metrics.json's recon_angles and angles).
std::string angle_stats_json(const AngleStats& stats);

}  // namespace pony::eval
