// tracks.h: instance tracks over time and which of their frames survive the filters.
//
// A track is one instance id followed through the video (ids come from the masks, see
// mask_reader.h). Per frame it records the instance's tight mask box, its area, whether another
// instance intrudes into its dilated box (REFERENCE 1.1 drops "crops where two or more masks
// overlap": such a crop would show two animals and a mask of one), and its motion (motion_filter.h).
// A frame is kept when the instance is present, not overlapped and moving at least min_motion;
// kept frames in a row form a segment, a dropped frame ends it, and segments shorter than
// min_length are dropped.
#pragma once
#include <cstdint>
#include <map>
#include <vector>

#include <opencv2/core.hpp>

#include "core/prep/mask_reader.h"

namespace pony::data {

struct Observation {
  bool present = false;
  cv::Rect box;          // tight box of the mask, full-frame pixels
  int64_t area = 0;      // mask pixels
  bool overlap = false;  // another instance's mask reaches into the dilated box
  double motion = 0;     // median flow magnitude inside the mask, px per frame
};

struct Track {
  int id = 0;
  std::vector<Observation> frames;  // indexed by video frame; absent frames default
};

struct OverlapRule {
  // The box is grown by this fraction of its longer side on every side before the test.
  double dilate = 0.1;
  // Overlap when the other instances' pixels inside the grown box exceed this fraction of the
  // instance's own area (0: any pixel).
  double min_fraction = 0.01;
};

class TrackSet {
 public:
  // Records frame `frame` (frames come in increasing order, each once).
  void add_frame(int64_t frame, const std::vector<InstanceMask>& instances, const OverlapRule& rule);
  void set_motion(int id, int64_t frame, double motion);
  // Grows every track to `frames` entries (absent at the end).
  void finish(int64_t frames);
  const std::map<int, Track>& tracks() const { return tracks_; }

 private:
  std::map<int, Track> tracks_;
};

struct Segment {
  int64_t first = 0, last = 0;  // video frames, inclusive
  int64_t length() const { return last - first + 1; }
};

struct TrackPlan {
  int id = 0;
  std::vector<Segment> segments;
  int64_t present = 0, kept = 0, dropped_overlap = 0, dropped_motion = 0, dropped_short = 0;
};

// Overlap is counted before motion: a frame dropped for overlap does not count as low motion.
// `kept` counts the frames of the segments returned.
TrackPlan plan_track(const Track& track, double min_motion, int min_length);

}  // namespace pony::data
