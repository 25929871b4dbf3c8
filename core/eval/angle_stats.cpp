// angle_stats.cpp: per-group articulation statistics (angle_stats.h).
#include "core/eval/angle_stats.h"

#include <algorithm>
#include <cmath>
#include <map>
#include <utility>

#include <nlohmann/json.hpp>

#include "autodiff/error.h"
#include "render/skeleton.h"

namespace pony::eval {

namespace {

constexpr double kDeg = 180.0 / 3.14159265358979323846;

double temporal_std(const std::vector<double>& x) {
  double mean = 0;
  for (double v : x) mean += v / double(x.size());
  double var = 0;
  for (double v : x) var += (v - mean) * (v - mean);
  return std::sqrt(var / double(x.size()));
}

// Adds sequence s's per-axis statistics of `bones` into g (divided by the count at the end).
void accumulate(const Tensor& s, int64_t T, const std::vector<int>& bones, AngleGroupStats& g) {
  std::vector<double> a(static_cast<size_t>(T));
  for (int b : bones)
    for (int axis = 0; axis < 3; ++axis) {
      double sum_abs = 0;
      for (int64_t t = 0; t < T; ++t) {
        a[size_t(t)] = double(s[(t * kNumBones + b) * 3 + axis]);
        sum_abs += std::fabs(a[size_t(t)]);
      }
      g.std_deg[size_t(axis)] += temporal_std(a) * kDeg;
      g.mean_abs_deg[size_t(axis)] += sum_abs / double(T) * kDeg;
    }
}

// Adds the in-phase and anti-phase swing of the pairs (a[k], b[k]) of sequence s into g (divided
// by the count at the end).
void accumulate_pairs(const Tensor& s, int64_t T, const std::array<int, 2>& a, const std::array<int, 2>& b,
                      AngleGroupStats& g) {
  std::vector<double> in(static_cast<size_t>(T)), anti(static_cast<size_t>(T));
  for (size_t k = 0; k < a.size(); ++k) {
    for (int64_t t = 0; t < T; ++t) {
      const double x = double(s[(t * kNumBones + a[k]) * 3]), y = double(s[(t * kNumBones + b[k]) * 3]);
      in[size_t(t)] = (x + y) / 2;
      anti[size_t(t)] = (x - y) / 2;
    }
    g.swing_in_phase_std_deg += temporal_std(in) * kDeg;
    g.swing_anti_phase_std_deg += temporal_std(anti) * kDeg;
  }
}

void divide(AngleGroupStats& g, double n) {
  for (int axis = 0; axis < 3; ++axis) {
    g.std_deg[size_t(axis)] /= n;
    g.mean_abs_deg[size_t(axis)] /= n;
  }
}

void divide_pairs(AngleGroupStats& g, double n) {
  g.swing_in_phase_std_deg /= n;
  g.swing_anti_phase_std_deg /= n;
}

}  // namespace

AngleStats angle_stats(const std::vector<Tensor>& sequences) {
  PONY_CHECK(!sequences.empty(), "angle_stats: no sequences");
  std::vector<int> body, top, middle, foot;
  for (int b = 0; b < 8; ++b) body.push_back(b);
  for (int q = 0; q < 4; ++q) {
    foot.push_back(8 + 3 * q);
    middle.push_back(9 + 3 * q);
    top.push_back(10 + 3 * q);
  }
  AngleStats r;
  for (size_t i = 0; i < sequences.size(); ++i) {
    const Tensor& s = sequences[i];
    const Shape& sh = s.shape();
    PONY_CHECK(sh.ndim == 3 && sh[0] >= 2 && sh[1] == kNumBones && sh[2] == 3, "angle_stats: sequence ", i, " is ",
               sh.str(), ", expected [T >= 2, ", kNumBones, ", 3]");
    for (int64_t k = 0; k < s.numel(); ++k)
      PONY_CHECK(std::isfinite(double(s[k])), "angle_stats: sequence ", i, " has a non-finite angle at element ", k);
    accumulate(s, sh[0], body, r.body);
    accumulate(s, sh[0], top, r.leg_top);
    accumulate(s, sh[0], middle, r.leg_middle);
    accumulate(s, sh[0], foot, r.leg_foot);
    // Pairs: front Q0 with Q3, hind Q1 with Q2 (render/skeleton.h); bone = level + 3q.
    for (auto [level, g] : {std::pair{8, &r.leg_foot}, std::pair{9, &r.leg_middle}, std::pair{10, &r.leg_top}})
      accumulate_pairs(s, sh[0], {level, level + 3}, {level + 9, level + 6}, *g);
    r.frames += int(sh[0]);
  }
  r.sequences = int(sequences.size());
  divide(r.body, double(body.size()) * r.sequences);
  divide(r.leg_top, double(top.size()) * r.sequences);
  divide(r.leg_middle, double(middle.size()) * r.sequences);
  divide(r.leg_foot, double(foot.size()) * r.sequences);
  for (AngleGroupStats* g : {&r.leg_top, &r.leg_middle, &r.leg_foot}) divide_pairs(*g, 2.0 * r.sequences);
  return r;
}

std::optional<AngleStats> prediction_angle_stats(const std::vector<FramePrediction>& predictions) {
  std::map<std::string, std::vector<const FramePrediction*>> by_sequence;
  for (const FramePrediction& p : predictions) {
    if (p.angles.empty()) return std::nullopt;
    PONY_CHECK(p.angles.size() == size_t(kNumBones) * 3, "prediction_angle_stats: ", p.sequence, " frame ", p.frame,
               " has ", p.angles.size(), " angles, expected ", kNumBones, " x 3");
    by_sequence[p.sequence].push_back(&p);
  }
  std::vector<Tensor> sequences;
  for (auto& [name, frames] : by_sequence) {
    if (frames.size() < 2) continue;
    std::stable_sort(frames.begin(), frames.end(),
                     [](const FramePrediction* a, const FramePrediction* b) { return a->frame < b->frame; });
    Tensor s(Shape{int64_t(frames.size()), kNumBones, 3});
    for (size_t t = 0; t < frames.size(); ++t)
      std::copy(frames[t]->angles.begin(), frames[t]->angles.end(), s.data() + int64_t(t) * kNumBones * 3);
    sequences.push_back(std::move(s));
  }
  if (sequences.empty()) return std::nullopt;
  return angle_stats(sequences);
}

std::string angle_stats_json(const AngleStats& a) {
  const auto group = [](const AngleGroupStats& g) {
    return nlohmann::json{{"std_deg", g.std_deg}, {"mean_abs_deg", g.mean_abs_deg}};
  };
  const auto leg = [&](const AngleGroupStats& g) {
    nlohmann::json j = group(g);
    j["swing_in_phase_std_deg"] = g.swing_in_phase_std_deg;
    j["swing_anti_phase_std_deg"] = g.swing_anti_phase_std_deg;
    return j;
  };
  const nlohmann::json j = {{"body", group(a.body)},       {"leg_top", leg(a.leg_top)},
                            {"leg_middle", leg(a.leg_middle)}, {"leg_foot", leg(a.leg_foot)},
                            {"sequences", a.sequences},    {"frames", a.frames}};
  return j.dump();
}

}  // namespace pony::eval
