// clip_loader.h: T-frame training samples (clips) from a scanned dataset split (REFERENCE 1.2),
// with shuffling, random flips and a background prefetch so that training never waits on I/O.
//
// Samples: every frame k of every sequence with k % stride == 0 starts one sample (stride 1 for
// train, stride T for test). A sample loads frames [k, k+T) clipped to the sequence; when k is the
// last frame, k moves back by one so that two frames are loaded (as the reference does; with T = 1
// this means the last frame is never loaded and the one before it twice). A window that is short
// is padded at the FRONT by repeating the first loaded frame; the flip is applied before padding.
//
// Clip shapes (T = frames, S = image size, row-major, channel fastest; see frame_tensors.h for
// what each map holds): rgb [T,S,S,3], mask [T,S,S], dt [T,S,S,2] (pixels, not divided by S),
// valid [T,S,S], feat [T,S,S,16] (empty unless every loaded frame has a feat16 file).
// A clip at S = 256, T = 10 takes about 60 MB (features are 70% of it).
//
// Determinism: the order of epoch e is a Fisher-Yates shuffle seeded by (seed, e), and the flip of
// the sample at position p of epoch e is drawn from (seed, e, p), so the sequence of clips next()
// returns depends only on the seed, never on thread timing: workers may finish out of order, but
// next() hands clips out in ticket order.
#pragma once
#include <condition_variable>
#include <cstdint>
#include <exception>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "core/data/dataset_format.h"
#include "core/data/dataset_scan.h"

namespace pony::data {

struct Clip {
  int frames = 0, size = 0;  // T and S
  std::vector<float> rgb, mask, dt, valid, feat;
  std::vector<BoxRecord> boxes;                         // [T] (flipped boxes when flipped)
  std::vector<std::string> frame_ids;                   // [T] (padding repeats the first id)
  std::vector<std::optional<GroundTruth>> ground_truth;  // [T]; set where a _gt.json exists
  std::string sequence;                                 // directory name
  int part = 0;                                         // Sequence::part
  size_t sequence_index = 0;                            // into DatasetIndex::sequences
  int first_frame = 0;                                  // index of the first loaded frame in the sequence
  int padded = 0;                                       // frames of front padding
  bool flipped = false;
  uint64_t epoch = 0;    // for clips from ClipLoader::next
  size_t position = 0;   // position within that epoch's order
};

// The reference's (seq_idx, start_frame_idx).
struct Sample {
  size_t sequence = 0;
  int start = 0;
};

struct LoaderOptions {
  int frames = 10;          // T
  int image_size = 0;       // S; 0 = the dataset's image size
  int stride = 1;           // 1 for train, T for test; 0 means T
  bool shuffle = true;      // reshuffle every epoch
  uint64_t seed = 0;
  bool flip = false;        // random horizontal flip with p = 0.5
  int prefetch = 4;         // clips loaded ahead (including those in flight); bounds memory
  int threads = 2;          // loader threads; 0 = load synchronously inside next()
  bool features = true;     // decode feat16 when present
  bool ground_truth = true; // read _gt.json when present
};

std::vector<Sample> enumerate_samples(const DatasetIndex& index, int frames, int stride);
// The frames [first, last) of a sequence of `length` frames that a sample starting at `start` loads.
std::pair<int, int> sample_window(int length, int start, int frames);
// Loads one sample synchronously. Throws pony::Error naming the file on read errors.
Clip load_clip(const DatasetIndex& index, const Sample& sample, const LoaderOptions& options, bool flip);

class ClipLoader {
 public:
  // Throws pony::Error when the options are invalid or the index has no samples.
  ClipLoader(const DatasetIndex& index, const LoaderOptions& options);
  ~ClipLoader();  // stops the workers; returns after at most the loads in flight finish
  ClipLoader(const ClipLoader&) = delete;
  ClipLoader& operator=(const ClipLoader&) = delete;

  // The next clip; epochs follow one another forever. A load error is thrown here as pony::Error
  // naming the file; that sample is then skipped and the following call continues with the next.
  Clip next();
  // Moves past the next n clips without loading them: the clip next() returns afterwards is the
  // one it would have returned after n calls. A resumed phase skips the clips its finished steps
  // consumed this way (loading them took longer than the steps themselves late in a phase).
  void skip(uint64_t n);
  size_t size() const { return samples_.size(); }  // samples per epoch
  const std::vector<Sample>& samples() const { return samples_; }
  // Sample i in dataset order, loaded synchronously, never flipped: for evaluation, iterate
  // i = 0 .. size()-1 (or use shuffle = false and call next() size() times, prefetched).
  Clip get(size_t i) const;

  // The sample order of an epoch and the flip of a position (exposed for tests and logging).
  std::vector<size_t> epoch_order(uint64_t epoch) const;
  bool flip_at(uint64_t epoch, size_t position) const;

 private:
  struct Result {
    std::optional<Clip> clip;
    std::exception_ptr error;
  };
  Clip load_ticket(uint64_t ticket, const std::vector<size_t>& order) const;
  std::shared_ptr<const std::vector<size_t>> order_locked(uint64_t epoch);
  void drop_finished_orders_locked();  // mutex_ held
  void worker();

  DatasetIndex index_;
  LoaderOptions options_;
  std::vector<Sample> samples_;

  std::mutex mutex_;
  std::condition_variable work_cv_, ready_cv_;
  bool stop_ = false;
  uint64_t claimed_ = 0;    // next ticket a worker takes
  uint64_t delivered_ = 0;  // next ticket next() returns
  std::map<uint64_t, Result> ready_;
  std::map<uint64_t, std::shared_ptr<const std::vector<size_t>>> orders_;
  std::vector<std::thread> threads_;
};

}  // namespace pony::data
