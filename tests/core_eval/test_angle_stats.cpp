// test_angle_stats.cpp: angle_stats on hand-made articulation sequences whose statistics are known
// in closed form (a sinusoidal leg swing, a constant body bend), and its errors.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <vector>

#include "autodiff/error.h"
#include "core/eval/angle_stats.h"
#include "core/eval/metrics_json.h"

#include <nlohmann/json.hpp>

using namespace pony;
using namespace pony::eval;

namespace {

constexpr double kPi = 3.14159265358979323846;

// T frames: every leg's top bone swings in x as A sin(2 pi t / T) (a whole number of periods:
// standard deviation A / sqrt(2), mean |.| 2A / pi in the limit); body bone 3 is bent by a
// constant c in z; all else 0.
Tensor swing(int64_t T, double A, double c) {
  Tensor s(Shape{T, 20, 3});
  for (int64_t t = 0; t < T; ++t) {
    for (int q = 0; q < 4; ++q) s[(t * 20 + 10 + 3 * q) * 3 + 0] = real(A * std::sin(2 * kPi * double(t) / double(T)));
    s[(t * 20 + 3) * 3 + 2] = real(c);
  }
  return s;
}

TEST(AngleStats, SwingAndConstantBendHaveTheirClosedForms) {
  const double A = 0.5, c = 0.2, deg = 180 / kPi;
  const AngleStats r = angle_stats({swing(400, A, c), swing(400, A, c)});
  EXPECT_EQ(r.sequences, 2);
  EXPECT_EQ(r.frames, 800);
  EXPECT_NEAR(r.leg_top.std_deg[0], A / std::sqrt(2.0) * deg, 1e-3);
  EXPECT_NEAR(r.leg_top.mean_abs_deg[0], 2 * A / kPi * deg, 1e-2);
  EXPECT_EQ(r.leg_top.std_deg[1], 0);
  EXPECT_EQ(r.leg_middle.std_deg[0], 0);
  EXPECT_EQ(r.leg_foot.mean_abs_deg[0], 0);
  // One bone of eight bent by c, never moving.
  EXPECT_NEAR(r.body.mean_abs_deg[2], c * deg / 8, 1e-4);
  EXPECT_NEAR(r.body.std_deg[2], 0, 1e-4);
  EXPECT_EQ(r.body.std_deg[0], 0);
}

// Top bones swinging A sin: the right legs (Q0, Q1) as `right` times it, the left (Q3, Q2) as
// `left` times it.
Tensor pair_swing(int64_t T, double A, double right, double left) {
  Tensor s(Shape{T, 20, 3});
  for (int64_t t = 0; t < T; ++t) {
    const double v = A * std::sin(2 * kPi * double(t) / double(T));
    for (int q = 0; q < 4; ++q) s[(t * 20 + 10 + 3 * q) * 3 + 0] = real(v * (q < 2 ? right : left));
  }
  return s;
}

TEST(AngleStats, PairSwingSplitsIntoInPhaseAndAntiPhase) {
  const double A = 0.5, deg = 180 / kPi, unit = A / std::sqrt(2.0) * deg;
  const AngleStats walk = angle_stats({pair_swing(400, A, 1, -1)});  // the legs of a pair opposed
  EXPECT_NEAR(walk.leg_top.swing_anti_phase_std_deg, unit, 1e-3);
  EXPECT_NEAR(walk.leg_top.swing_in_phase_std_deg, 0, 1e-9);
  EXPECT_NEAR(walk.leg_top.std_deg[0], unit, 1e-3);
  const AngleStats bound = angle_stats({pair_swing(400, A, 1, 1)});  // both legs alike
  EXPECT_NEAR(bound.leg_top.swing_in_phase_std_deg, unit, 1e-3);
  EXPECT_NEAR(bound.leg_top.swing_anti_phase_std_deg, 0, 1e-9);
  // One leg of each pair still: half of the swing each way.
  const AngleStats one = angle_stats({pair_swing(400, A, 1, 0)});
  EXPECT_NEAR(one.leg_top.swing_in_phase_std_deg, unit / 2, 1e-3);
  EXPECT_NEAR(one.leg_top.swing_anti_phase_std_deg, unit / 2, 1e-3);
  EXPECT_EQ(one.leg_middle.swing_in_phase_std_deg, 0);
  EXPECT_EQ(one.leg_foot.swing_anti_phase_std_deg, 0);
  const nlohmann::json j = nlohmann::json::parse(angle_stats_json(walk));
  EXPECT_NEAR(j.at("leg_top").at("swing_anti_phase_std_deg").get<double>(), unit, 1e-3);
  EXPECT_FALSE(j.at("body").contains("swing_anti_phase_std_deg"));
}

TEST(AngleStats, AveragesOverSequences) {
  // A still sequence beside a swinging one halves the swing's statistics.
  const AngleStats r = angle_stats({swing(400, 0.5, 0), swing(400, 0, 0)});
  const AngleStats one = angle_stats({swing(400, 0.5, 0)});
  EXPECT_NEAR(r.leg_top.std_deg[0], one.leg_top.std_deg[0] / 2, 1e-9);
}

TEST(AngleStats, BadSequencesAreNamed) {
  EXPECT_THROW(angle_stats({}), Error);
  try {
    angle_stats({swing(8, 0.1, 0), Tensor(Shape{8, 19, 3})});
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("sequence 1"), std::string::npos) << e.what();
  }
  EXPECT_THROW(angle_stats({Tensor(Shape{1, 20, 3})}), Error);  // one frame has no motion to measure
  Tensor nan = swing(8, 0.1, 0);
  nan[5] = std::numeric_limits<real>::quiet_NaN();
  EXPECT_THROW(angle_stats({nan}), Error);
}

// A frame's prediction whose top leg bones are at `x` radians in x.
FramePrediction frame_at(const std::string& sequence, int64_t frame, double x) {
  FramePrediction p;
  p.sequence = sequence;
  p.frame = frame;
  p.angles.assign(60, 0.f);
  for (int q = 0; q < 4; ++q) p.angles[size_t(10 + 3 * q) * 3] = float(x);
  return p;
}

TEST(AngleStats, PredictionsAreGroupedBySequenceInFrameOrder) {
  // "a": frames given out of order, x = 0, 0.2, 0, 0.2 by frame (std 0.1 rad); "b": x constant;
  // "c": a single frame, left out.
  const std::vector<FramePrediction> p = {frame_at("a", 3, 0.2), frame_at("b", 0, 0.3), frame_at("a", 0, 0.0),
                                          frame_at("c", 0, 1.0), frame_at("a", 2, 0.0), frame_at("b", 1, 0.3),
                                          frame_at("a", 1, 0.2)};
  const std::optional<AngleStats> r = prediction_angle_stats(p);
  ASSERT_TRUE(r.has_value());
  EXPECT_EQ(r->sequences, 2);
  EXPECT_EQ(r->frames, 6);
  const double deg = 180 / kPi;
  EXPECT_NEAR(r->leg_top.std_deg[0], 0.1 * deg / 2, 1e-4);            // (0.1 + 0) / 2 sequences
  EXPECT_NEAR(r->leg_top.mean_abs_deg[0], (0.1 + 0.3) * deg / 2, 1e-4);
  // metrics.json carries them; without angles (articulation off) the key is null.
  EvalReport report;
  report.angles = r;
  const nlohmann::json j = nlohmann::json::parse(metrics_to_json(report));
  EXPECT_NEAR(j.at("angles").at("leg_top").at("std_deg").at(0).get<double>(), r->leg_top.std_deg[0], 1e-12);
  EXPECT_TRUE(j.at("definitions").contains("angles"));
  std::vector<FramePrediction> off = p;
  off[2].angles.clear();
  EXPECT_FALSE(prediction_angle_stats(off).has_value());
  EXPECT_TRUE(nlohmann::json::parse(metrics_to_json(EvalReport{})).at("angles").is_null());
  std::vector<FramePrediction> bad = p;
  bad[1].angles.resize(59);
  EXPECT_THROW(prediction_angle_stats(bad), Error);
}

}  // namespace
