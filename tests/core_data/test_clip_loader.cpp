// test_clip_loader.cpp: windows (stride, the last-frame edge case, front padding), determinism of
// the shuffled, flipped and prefetched sample stream, and errors and shutdown of the workers.
#include <gtest/gtest.h>

#include <chrono>
#include <set>
#include <thread>

#include "autodiff/error.h"
#include "core/data/clip_loader.h"
#include "core/data/dataset_scan.h"
#include "dataset_builder.h"

namespace pony::data {
namespace {

using testing::FrameSpec;
using testing::TempDir;
namespace fs = std::filesystem;

ScanOptions quiet() {
  ScanOptions o;
  o.on_warning = [](const std::string&) {};
  return o;
}

// Sequences of 5 and 2 frames (8 x 8, features 4 x 4), distinct contents per frame.
struct TwoSequences : ::testing::Test {
  TempDir tmp;
  DatasetIndex index;
  void SetUp() override {
    FrameSpec spec;
    spec.feat_size = 4;
    spec.box = "1 -3 0 20 20 40 30 0\n";  // pokes out on the left, so flips change the valid mask
    testing::write_sequence(tmp.path() / "train" / "long", 5, spec, 10);
    testing::write_sequence(tmp.path() / "train" / "short", 2, spec, 20);
    index = scan_dataset(tmp.path(), "train", quiet());
  }
};

TEST_F(TwoSequences, WindowsFollowTheReference) {
  // Stride 1: every frame starts a sample.
  const auto train = enumerate_samples(index, 3, 1);
  ASSERT_EQ(train.size(), 7u);
  EXPECT_EQ(train[4].sequence, 0u);
  EXPECT_EQ(train[4].start, 4);
  EXPECT_EQ(train[5].sequence, 1u);
  // Stride T: starts 0, 3 of the 5-frame sequence and 0 of the 2-frame one.
  const auto test = enumerate_samples(index, 3, 3);
  ASSERT_EQ(test.size(), 3u);
  EXPECT_EQ(test[1].start, 3);
  EXPECT_EQ(test[2].sequence, 1u);
  LoaderOptions options;
  options.frames = 3;
  options.stride = 0;  // = T
  EXPECT_EQ(ClipLoader(index, [&] { auto o = options; o.threads = 0; return o; }()).size(), 3u);

  EXPECT_EQ(sample_window(5, 0, 3), std::make_pair(0, 3));
  EXPECT_EQ(sample_window(5, 3, 3), std::make_pair(3, 5));
  EXPECT_EQ(sample_window(5, 4, 3), std::make_pair(3, 5));  // the last frame moves back by one
  EXPECT_EQ(sample_window(2, 1, 3), std::make_pair(0, 2));
  EXPECT_EQ(sample_window(5, 4, 1), std::make_pair(3, 4));  // the reference's T = 1 quirk
  EXPECT_THROW(sample_window(5, 5, 3), Error);
}

TEST_F(TwoSequences, ShortWindowsArePaddedAtTheFront) {
  LoaderOptions options;
  options.frames = 4;
  const Clip clip = load_clip(index, {0, 4}, options, false);  // loads frames 3, 4
  EXPECT_EQ(clip.first_frame, 3);
  EXPECT_EQ(clip.padded, 2);
  EXPECT_EQ(clip.frame_ids, (std::vector<std::string>{"000003", "000003", "000003", "000004"}));
  const size_t p = 8 * 8;
  auto frame = [&](const std::vector<float>& v, int t, size_t per) {
    return std::vector<float>(v.begin() + t * p * per, v.begin() + (t + 1) * p * per);
  };
  for (int t = 0; t < 2; ++t) {
    EXPECT_EQ(frame(clip.rgb, t, 3), frame(clip.rgb, 2, 3));
    EXPECT_EQ(frame(clip.dt, t, 2), frame(clip.dt, 2, 2));
    EXPECT_EQ(frame(clip.feat, t, kFeatureChannels), frame(clip.feat, 2, kFeatureChannels));
  }
  EXPECT_NE(frame(clip.rgb, 2, 3), frame(clip.rgb, 3, 3));  // frames 3 and 4 differ
  // The same frames unpadded: the last two frames of a 2-frame window.
  options.frames = 2;
  const Clip two = load_clip(index, {0, 3}, options, false);
  EXPECT_EQ(frame(two.rgb, 0, 3), frame(clip.rgb, 2, 3));
  EXPECT_EQ(frame(two.rgb, 1, 3), frame(clip.rgb, 3, 3));
}

// What identifies a clip, and a digest of its contents.
std::tuple<size_t, int, bool, double> signature(const Clip& c) {
  double sum = 0;
  for (size_t i = 0; i < c.rgb.size(); ++i) sum += c.rgb[i] * double(i % 97 + 1);
  for (size_t i = 0; i < c.valid.size(); ++i) sum += c.valid[i] * double(i % 89 + 1);
  return {c.sequence_index, c.first_frame, c.flipped, sum};
}

TEST_F(TwoSequences, SameSeedGivesTheSameStreamWithPrefetch) {
  LoaderOptions options;
  options.frames = 2;
  options.seed = 42;
  options.flip = true;
  options.prefetch = 3;
  options.threads = 2;
  ClipLoader a(index, options), b(index, options);
  options.threads = 0;
  ClipLoader sync(index, options);
  options.seed = 43;
  options.threads = 2;
  ClipLoader other(index, options);
  const size_t n = a.size();
  ASSERT_EQ(n, 7u);
  std::vector<Clip> first;
  int flips = 0;
  bool differs = false;
  for (size_t i = 0; i < 3 * n; ++i) {
    const Clip ca = a.next();
    if (i % 2 == 0) std::this_thread::sleep_for(std::chrono::milliseconds(1));  // vary the timing
    const Clip cb = b.next(), cs = sync.next(), co = other.next();
    ASSERT_EQ(ca.epoch, i / n);
    ASSERT_EQ(ca.position, i % n);
    ASSERT_EQ(signature(ca), signature(cb)) << i;
    ASSERT_EQ(signature(ca), signature(cs)) << i;
    ASSERT_EQ(ca.rgb, cb.rgb);
    ASSERT_EQ(ca.dt, cb.dt);
    ASSERT_EQ(ca.feat, cb.feat);
    differs = differs || signature(ca) != signature(co);
    flips += ca.flipped;
    if (i < n) first.push_back(ca);
  }
  EXPECT_TRUE(differs);
  EXPECT_GT(flips, 0);
  EXPECT_LT(flips, int(3 * n));
  // Each epoch is a permutation of the samples, and epochs are shuffled differently.
  for (uint64_t e = 0; e < 3; ++e) {
    const auto order = a.epoch_order(e);
    EXPECT_EQ(std::set<size_t>(order.begin(), order.end()).size(), n);
  }
  EXPECT_NE(a.epoch_order(0), a.epoch_order(1));
  // The clip at position i is the sample order[i], flipped as flip_at says.
  for (size_t i = 0; i < n; ++i) {
    const Sample& s = a.samples()[a.epoch_order(0)[i]];
    EXPECT_EQ(first[i].sequence_index, s.sequence);
    EXPECT_EQ(first[i].flipped, a.flip_at(0, i));
  }
}

TEST_F(TwoSequences, UnshuffledIterationVisitsEverySampleInOrder) {
  LoaderOptions options;
  options.frames = 3;
  options.shuffle = false;
  options.stride = 0;
  ClipLoader loader(index, options);
  ASSERT_EQ(loader.size(), 3u);
  for (size_t i = 0; i < loader.size(); ++i) {
    const Clip c = loader.next();
    const Clip g = loader.get(i);
    EXPECT_EQ(c.sequence_index, loader.samples()[i].sequence);
    EXPECT_EQ(c.first_frame, g.first_frame);
    EXPECT_FALSE(c.flipped);
    EXPECT_EQ(c.rgb, g.rgb);
  }
}

TEST_F(TwoSequences, WorkerErrorsReachNextAndLoadingContinues) {
  // Delete a file after the scan: the sample that needs it fails inside a worker.
  const fs::path gone = index.sequences[1].frames[1].mask;
  fs::remove(gone);
  LoaderOptions options;
  options.frames = 2;
  options.shuffle = false;
  options.threads = 2;
  ClipLoader loader(index, options);
  int errors = 0;
  for (size_t i = 0; i < loader.size(); ++i) {
    try {
      const Clip c = loader.next();
      EXPECT_EQ(c.sequence_index, loader.samples()[i].sequence);
    } catch (const Error& e) {
      ++errors;
      EXPECT_EQ(loader.samples()[i].sequence, 1u) << e.what();
      EXPECT_NE(std::string(e.what()).find(gone.string()), std::string::npos) << e.what();
    }
  }
  EXPECT_EQ(errors, 2);  // both samples of the short sequence load its frame 1
  EXPECT_NO_THROW(loader.next());  // the next epoch starts with a good sample
}

TEST_F(TwoSequences, SkipGivesTheStreamOfNextCallsWithoutLoading) {
  LoaderOptions options;
  options.frames = 2;
  options.seed = 7;
  options.flip = true;
  options.prefetch = 3;
  for (int threads : {2, 0}) {
    options.threads = threads;
    ClipLoader reference(index, options), skipping(index, options);
    const size_t n = reference.size();
    std::vector<std::tuple<size_t, int, bool, double>> stream;
    for (size_t i = 0; i < 4 * n; ++i) stream.push_back(signature(reference.next()));
    // next, skip 0, skip within the epoch, skip across two epochs, next...
    size_t at = 0;
    auto expect_next = [&] {
      ASSERT_EQ(signature(skipping.next()), stream[at]) << threads << " threads, clip " << at;
      ++at;
    };
    expect_next();
    skipping.skip(0);
    expect_next();
    skipping.skip(3);
    at += 3;
    expect_next();
    std::this_thread::sleep_for(std::chrono::milliseconds(20));  // let the workers load ahead
    skipping.skip(2 * n + 1);
    at += 2 * n + 1;
    while (at < stream.size()) expect_next();
  }
  // Skipped clips are not loaded: the short sequence's samples (the last two in order) cannot be,
  // yet skipping past them throws nothing, with workers or without.
  fs::remove(index.sequences[1].frames[1].mask);
  options.shuffle = false;
  for (int threads : {2, 0}) {
    options.threads = threads;
    ClipLoader loader(index, options);
    ASSERT_EQ(loader.size(), 7u);
    for (int i = 0; i < 5; ++i) EXPECT_EQ(loader.next().sequence_index, 0u);
    loader.skip(2);
    const Clip c = loader.next();
    EXPECT_EQ(c.epoch, 1u);
    EXPECT_EQ(c.position, 0u);
  }
}

TEST_F(TwoSequences, DestructorDoesNotHangOnAFullQueue) {
  LoaderOptions options;
  options.frames = 2;
  options.prefetch = 4;
  options.threads = 3;
  const auto start = std::chrono::steady_clock::now();
  {
    ClipLoader idle(index, options);  // never read
    ClipLoader loader(index, options);
    loader.next();
    std::this_thread::sleep_for(std::chrono::milliseconds(100));  // workers fill the queue, then wait
  }
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  EXPECT_LT(seconds, 5.0);
}

TEST_F(TwoSequences, BadOptionsAreErrors) {
  LoaderOptions options;
  options.frames = 0;
  EXPECT_THROW(ClipLoader(index, options), Error);
  options.frames = 2;
  options.threads = -1;
  EXPECT_THROW(ClipLoader(index, options), Error);
}

}  // namespace
}  // namespace pony::data
