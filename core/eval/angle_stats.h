// angle_stats.h: how much articulation sequences move, per bone group and axis: for each bone,
// the standard deviation of its angle over a sequence's frames and its mean absolute value,
// averaged over the group's bones and over the sequences; in degrees. It answers "are the
// predicted leg angles near zero?": `pony eval` reports it for the test predictions (angles),
// and `--motion` for the stage-1 reconstructions of its windows (recon_angles).
//
// Sequences are [T, 20, 3] Euler angles in radians (render/skeleton.h): body bones 0-7, then the
// four legs, three bones each, foot bone first (8 + 3q), middle (9 + 3q), top (10 + 3q, at the
// body). Axis 0 (x) is the leg's sagittal swing (REFERENCE.md section 6.3).
//
// For the leg groups, the swing of each left/right pair (the front legs Q0 and Q3, the hind legs
// Q1 and Q2) is also split into its in-phase part (a + b) / 2 and its anti-phase part (a - b) / 2,
// with their temporal standard deviations averaged like the rest. A walk or a trot swings the
// two legs of a pair in anti-phase; a network that moves both legs of a pair alike (the mirror
// symmetric pose that features blind to left and right favour) shows in-phase swing only.
// Rotation about x keeps its sign under the left/right mirror, so a + b is the in-phase part.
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
  double swing_in_phase_std_deg = 0;     // leg groups: the pairs' (a + b) / 2 on axis x
  double swing_anti_phase_std_deg = 0;   // leg groups: the pairs' (a - b) / 2 on axis x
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
// "sequences", "frames"}, the leg groups with "swing_in_phase_std_deg" and
// "swing_anti_phase_std_deg" too, as JSON text (metrics.json's recon_angles and angles).
std::string angle_stats_json(const AngleStats& stats);

}  // namespace pony::eval
