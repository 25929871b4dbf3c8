// test_scan_speed.cpp: not a test but a measurement, disabled by default: scans 1000 frames of
// 256 x 256 (PNG RGB, mask, feat16 at 64 x 64, box) and loads a few clips. Run with
//   test_core_data --gtest_also_run_disabled_tests --gtest_filter='*ScanSpeed*'
#include <gtest/gtest.h>

#include <chrono>
#include <cstdio>
#include <ctime>

#include "core/data/clip_loader.h"
#include "core/data/dataset_scan.h"
#include "dataset_builder.h"

namespace pony::data {
namespace {

double seconds_since(std::chrono::steady_clock::time_point t) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t).count();
}
// Process CPU time (all threads): robust on a machine shared with other jobs.
double cpu_seconds() { return double(std::clock()) / CLOCKS_PER_SEC; }

TEST(Measure, DISABLED_ScanSpeed) {
  testing::TempDir tmp;
  testing::FrameSpec spec;
  spec.size = 256;
  spec.feat_size = 64;
  spec.box = "0 10 10 300 300 640 480 1\n";
  auto t = std::chrono::steady_clock::now();
  // Write 20 frames and copy them: the contents do not matter for the timing.
  testing::write_sequence(tmp.path() / "seed", 20, spec);
  for (int s = 0; s < 50; ++s) {
    const auto dir = tmp.path() / "train" / ("seq" + std::to_string(s));
    std::filesystem::create_directories(dir);
    for (const auto& e : std::filesystem::directory_iterator(tmp.path() / "seed"))
      std::filesystem::copy_file(e.path(), dir / e.path().filename());
  }
  std::printf("wrote 1000 frames in %.2f s\n", seconds_since(t));
  for (int threads : {1, 2, 4}) {
    for (bool full : {false, true}) {
      ScanOptions options;
      options.threads = threads;
      options.full_decode = full;
      t = std::chrono::steady_clock::now();
      const double c = cpu_seconds();
      const DatasetIndex index = scan_dataset(tmp.path(), "train", options);
      std::printf("scan %zu frames, %d thread(s)%s: %.3f s wall, %.3f s CPU\n", index.num_frames(), threads,
                  full ? ", full decode" : "", seconds_since(t), cpu_seconds() - c);
    }
  }
  const DatasetIndex index = scan_dataset(tmp.path(), "train", {});
  for (int threads : {0, 1, 2}) {
    LoaderOptions options;
    options.frames = 10;
    options.threads = threads;
    ClipLoader loader(index, options);
    loader.next();
    t = std::chrono::steady_clock::now();
    const double c = cpu_seconds();
    for (int i = 0; i < 8; ++i) loader.next();
    std::printf("clips T=10 S=256, %d loader thread(s): %.1f ms wall, %.1f ms CPU per clip\n", threads,
                seconds_since(t) / 8 * 1e3, (cpu_seconds() - c) / 8 * 1e3);
  }
}

}  // namespace
}  // namespace pony::data
