// tracks.cpp: TrackSet and plan_track of tracks.h.
#include "core/prep/tracks.h"

#include <algorithm>
#include <cmath>

#include <opencv2/imgproc.hpp>

#include "autodiff/error.h"

namespace pony::data {

void TrackSet::add_frame(int64_t frame, const std::vector<InstanceMask>& instances, const OverlapRule& rule) {
  PONY_CHECK(frame >= 0, "tracks: negative frame ", frame);
  std::vector<cv::Rect> boxes(instances.size());
  std::vector<int64_t> areas(instances.size());
  for (size_t i = 0; i < instances.size(); ++i) {
    boxes[i] = cv::boundingRect(instances[i].mask);
    areas[i] = cv::countNonZero(instances[i].mask);
  }
  for (size_t i = 0; i < instances.size(); ++i) {
    if (areas[i] == 0) continue;
    Track& t = tracks_[instances[i].id];
    t.id = instances[i].id;
    PONY_CHECK(int64_t(t.frames.size()) <= frame, "tracks: frame ", frame, " added twice for instance ", t.id);
    t.frames.resize(size_t(frame + 1));
    Observation& o = t.frames[size_t(frame)];
    o.present = true;
    o.box = boxes[i];
    o.area = areas[i];
    const cv::Rect& b = boxes[i];
    const int grow = int(std::ceil(rule.dilate * std::max(b.width, b.height)));
    const cv::Rect frame_rect(0, 0, instances[i].mask.cols, instances[i].mask.rows);
    const cv::Rect grown = cv::Rect(b.x - grow, b.y - grow, b.width + 2 * grow, b.height + 2 * grow) & frame_rect;
    int64_t intruding = 0;
    for (size_t j = 0; j < instances.size(); ++j) {
      if (j == i || areas[j] == 0 || (boxes[j] & grown).empty()) continue;
      intruding += cv::countNonZero(instances[j].mask(grown));
    }
    o.overlap = intruding > 0 && double(intruding) > rule.min_fraction * double(areas[i]);
  }
}

void TrackSet::set_motion(int id, int64_t frame, double motion) {
  auto it = tracks_.find(id);
  PONY_CHECK(it != tracks_.end() && frame >= 0 && frame < int64_t(it->second.frames.size()) &&
                 it->second.frames[size_t(frame)].present,
             "tracks: motion for instance ", id, " at frame ", frame, ", where it is not present");
  it->second.frames[size_t(frame)].motion = motion;
}

void TrackSet::finish(int64_t frames) {
  for (auto& [id, t] : tracks_) t.frames.resize(size_t(std::max<int64_t>(frames, int64_t(t.frames.size()))));
}

TrackPlan plan_track(const Track& track, double min_motion, int min_length) {
  TrackPlan plan;
  plan.id = track.id;
  const int64_t n = int64_t(track.frames.size());
  int64_t run_start = -1;
  auto close_run = [&](int64_t end_exclusive) {
    if (run_start < 0) return;
    const Segment s{run_start, end_exclusive - 1};
    if (s.length() >= min_length) {
      plan.segments.push_back(s);
      plan.kept += s.length();
    } else {
      plan.dropped_short += s.length();
    }
    run_start = -1;
  };
  for (int64_t f = 0; f < n; ++f) {
    const Observation& o = track.frames[size_t(f)];
    bool keep = false;
    if (o.present) {
      ++plan.present;
      if (o.overlap)
        ++plan.dropped_overlap;
      else if (o.motion < min_motion)
        ++plan.dropped_motion;
      else
        keep = true;
    }
    if (keep && run_start < 0) run_start = f;
    if (!keep) close_run(f);
  }
  close_run(n);
  return plan;
}

}  // namespace pony::data
