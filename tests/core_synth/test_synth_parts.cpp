// test_synth_parts.cpp: the pieces of the synthetic renderer that the dataset test does not pin
// down on its own: crop smoothing, the re-pointed crop camera, scene draws, the progress report.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <string>

#include "core/data/progress.h"
#include "core/synth/crop_tracker.h"
#include "core/synth/pinhole.h"
#include "core/synth/scene.h"

namespace {

using namespace pony::data;

TEST(CropTracker, SmoothedCropsContainTheirBoxesAndDoNotJitter) {
  std::vector<PixelBox> boxes;
  for (int i = 0; i < 40; ++i) {
    const double jitter = (i % 2 ? 6.0 : -6.0);  // a box that shakes by 12 px frame to frame
    const double cx = 400 + 5 * i + jitter, cy = 300;
    boxes.push_back({cx - 80, cy - 50, cx + 80, cy + 50});
  }
  const auto crops = smooth_crops(boxes);
  ASSERT_EQ(crops.size(), boxes.size());
  double max_step = 0;
  for (size_t i = 0; i < crops.size(); ++i) {
    const auto& c = crops[i];
    const auto& b = boxes[i];
    EXPECT_LE(c.x0(), b.x0);
    EXPECT_LE(c.y0(), b.y0);
    EXPECT_GE(c.x0() + c.side, b.x1);
    EXPECT_GE(c.y0() + c.side, b.y1);
    if (i > 0 && i + 1 < crops.size()) max_step = std::max(max_step, std::abs(c.cx - crops[i - 1].cx));
  }
  // The raw centre jumps by 12 +- 5 px per frame; the smoothed one moves by about the drift.
  EXPECT_LT(max_step, 8.0);
  EXPECT_THROW(smooth_crops({PixelBox{10, 10, 5, 20}}), pony::Error);
}

TEST(PinholeCamera, CropCameraSeesTheFullFramesCrop) {
  PinholeCamera full;
  full.width = 1280;
  full.height = 720;
  full.fov_y_deg = 35;
  full.w2c = look_at({3, 1.5, 4}, {0, 0.6, 0}, Eigen::Vector3d::UnitY());
  const double cx = 900, cy = 250, side = 180;
  const PinholeCamera crop = crop_camera(full, cx, cy, side, 96);
  // Both cameras share their centre.
  EXPECT_LT((crop.centre() - full.centre()).norm(), 1e-9);
  // Points seen at full-frame pixels inside the crop land at the matching crop pixels.
  const double F = full.focal_px();
  const Eigen::Matrix3d R = full.w2c.topLeftCorner<3, 3>();
  double worst = 0;
  for (double fx : {-0.5, 0.0, 0.5})
    for (double fy : {-0.5, 0.0, 0.5}) {
      const double u = cx + fx * side, v = cy + fy * side;
      const Eigen::Vector3d dir_cam((u - 640) / F, -(v - 360) / F, -1);
      const Eigen::Vector3d world = full.centre() + 5.0 * (R.transpose() * dir_cam);
      const Eigen::Vector2d want = full.project(world);
      ASSERT_NEAR(want.x(), u, 1e-6);
      const Eigen::Vector2d got = crop.project(world);
      const Eigen::Vector2d expect((fx + 0.5) * 96, (fy + 0.5) * 96);
      worst = std::max(worst, (got - expect).norm());
      if (fx == 0 && fy == 0) {
        EXPECT_LT((got - expect).norm(), 1e-6);
      }
    }
  // Approximately a crop: the tilted image plane moves the crop's corners by a few percent of
  // its side at this off-centre position.
  EXPECT_LT(worst, 0.05 * 96);
}

TEST(Scene, SameSeedSameSceneAndGaitSpeeds) {
  SceneOptions o;
  const std::vector<std::vector<std::string>> clips = {{"walk", "trot"}, {"gallop"}};
  const Scene a = draw_scene(o, clips, 42), b = draw_scene(o, clips, 42), c = draw_scene(o, clips, 43);
  EXPECT_EQ(a.clip, b.clip);
  EXPECT_EQ(a.heading_rad, b.heading_rad);
  EXPECT_EQ(a.distance, b.distance);
  EXPECT_NE(a.heading_rad, c.heading_rad);
  EXPECT_GT(gait_speed("horse_gallop"), gait_speed("trot"));
  EXPECT_GT(gait_speed("trot"), gait_speed("walk"));
  EXPECT_EQ(gait_speed("idle"), 0);
  // Root motion: the distance covered is the speed times the time (no turning).
  Scene s = a;
  s.yaw_rate = 0;
  s.speed = 1.5;
  BodyFrame body;
  body.length = 2;
  EXPECT_NEAR(root_position(s, body, 2.0).norm(), 6.0, 1e-9);
  s.yaw_rate = 0.3;  // turning shortens the chord but not by much over 2 s
  const double chord = root_position(s, body, 2.0).norm();
  EXPECT_LT(chord, 6.0);
  EXPECT_GT(chord, 5.5);
}

TEST(Progress, LogModeWritesPlainLinesWithCountAndRate) {
  std::FILE* f = std::tmpfile();
  ASSERT_NE(f, nullptr);
  {
    Progress p("unit", 5, "frames", Progress::Mode::kLog, f);
    for (int i = 0; i < 5; ++i) p.tick();
    EXPECT_EQ(p.done(), 5);
    p.finish();
    p.finish();  // once only
  }
  std::rewind(f);
  std::string text;
  char buf[256];
  while (std::fgets(buf, sizeof buf, f)) text += buf;
  std::fclose(f);
  EXPECT_NE(text.find("unit: done, 5 frames in"), std::string::npos) << text;
  EXPECT_EQ(text.find('\r'), std::string::npos);  // no terminal redraws in a log
  EXPECT_EQ(text.find("done"), text.rfind("done"));
  EXPECT_EQ(Progress::format_duration(7.2), "7s");
  EXPECT_EQ(Progress::format_duration(125), "2:05");
  EXPECT_EQ(Progress::format_duration(3725), "1:02:05");
}

TEST(Progress, TerminalModeRedrawsOneLine) {
  std::FILE* f = std::tmpfile();
  ASSERT_NE(f, nullptr);
  {
    Progress p("bar", 3, "frames", Progress::Mode::kTerminal, f);
    p.tick(3);
  }
  std::rewind(f);
  std::string text;
  char buf[512];
  while (std::fgets(buf, sizeof buf, f)) text += buf;
  std::fclose(f);
  EXPECT_NE(text.find("\rbar ["), std::string::npos) << text;
  EXPECT_NE(text.find("3/3 frames"), std::string::npos) << text;
  EXPECT_EQ(text.back(), '\n');
}

}  // namespace
