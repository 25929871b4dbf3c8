// camera_path.h: the full-frame camera of a sequence over time (scene.h's camera mode): orbit
// (the azimuth sweeps around the moving animal), follow (a fixed offset beside/behind the animal
// with a slow sway), static (fixed in the world, across the animal's path, far enough back that
// the whole path stays in view).
#pragma once
#include "core/synth/pinhole.h"
#include "core/synth/scene.h"

namespace pony::data {

struct CameraPathOptions {
  int full_width = 1280, full_height = 720;
  int frames = 16;  // the static camera frames the path over all of them
  double fps = 10;
};

// The full-frame camera at frame `frame`.
PinholeCamera full_frame_camera(const Scene& scene, const BodyFrame& body, const CameraPathOptions& options, int frame);

}  // namespace pony::data
