// clip_loader.cpp: windows, padding, shuffling and the prefetch workers (see clip_loader.h).
#include "core/data/clip_loader.h"

#include <algorithm>
#include <numeric>

#include "autodiff/error.h"
#include "core/data/frame_tensors.h"

namespace pony::data {

namespace {

uint64_t splitmix64(uint64_t x) {
  x += 0x9E3779B97F4A7C15ull;
  x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ull;
  x = (x ^ (x >> 27)) * 0x94D049BB133111EBull;
  return x ^ (x >> 31);
}

// A tiny generator of our own so that orders are the same with every standard library.
struct SplitMix {
  uint64_t state;
  uint64_t operator()() { return splitmix64(state++ * 0x9E3779B97F4A7C15ull + 1); }
};

int effective_stride(const LoaderOptions& o) { return o.stride == 0 ? o.frames : o.stride; }

void append(std::vector<float>& dst, const std::vector<float>& src) { dst.insert(dst.end(), src.begin(), src.end()); }

}  // namespace

std::vector<Sample> enumerate_samples(const DatasetIndex& index, int frames, int stride) {
  PONY_CHECK(frames >= 1 && stride >= 1, "clip loader: frames and stride must be at least 1, got ", frames, " and ",
             stride);
  std::vector<Sample> samples;
  for (size_t s = 0; s < index.sequences.size(); ++s) {
    const int length = int(index.sequences[s].frames.size());
    for (int k = 0; k < length; k += stride) samples.push_back({s, k});
  }
  return samples;
}

std::pair<int, int> sample_window(int length, int start, int frames) {
  PONY_CHECK(start >= 0 && start < length, "clip loader: sample start ", start, " outside a sequence of ", length,
             " frames");
  if (length <= start + 1) start = std::max(0, start - 1);
  return {start, std::min(length, start + frames)};
}

Clip load_clip(const DatasetIndex& index, const Sample& sample, const LoaderOptions& options, bool flip) {
  PONY_CHECK(sample.sequence < index.sequences.size(), "clip loader: sequence ", sample.sequence, " out of range");
  const Sequence& seq = index.sequences[sample.sequence];
  const auto [first, last] = sample_window(int(seq.frames.size()), sample.start, options.frames);
  const int size = options.image_size > 0 ? options.image_size : index.image_size;
  FrameLoadOptions frame_options{size, options.features, options.ground_truth};

  std::vector<FrameTensors> loaded;
  for (int i = first; i < last; ++i) {
    loaded.push_back(load_frame(seq.frames[size_t(i)], frame_options));
    if (flip) flip_frame(loaded.back());
  }
  const bool features =
      std::all_of(loaded.begin(), loaded.end(), [](const FrameTensors& f) { return !f.feat.empty(); });

  Clip clip;
  clip.frames = options.frames;
  clip.size = size;
  clip.sequence = seq.name;
  clip.part = seq.part;
  clip.sequence_index = sample.sequence;
  clip.first_frame = first;
  clip.padded = options.frames - int(loaded.size());
  clip.flipped = flip;
  const size_t pixels = size_t(size) * size, t = size_t(options.frames);
  clip.rgb.reserve(t * pixels * 3);
  clip.mask.reserve(t * pixels);
  clip.dt.reserve(t * pixels * 2);
  clip.valid.reserve(t * pixels);
  if (features) clip.feat.reserve(t * pixels * kFeatureChannels);
  for (int i = 0; i < options.frames; ++i) {
    const FrameTensors& f = loaded[size_t(std::max(0, i - clip.padded))];
    append(clip.rgb, f.rgb);
    append(clip.mask, f.mask);
    append(clip.dt, f.dt);
    append(clip.valid, f.valid);
    if (features) append(clip.feat, f.feat);
    clip.boxes.push_back(f.box);
    clip.frame_ids.push_back(f.id);
    clip.ground_truth.push_back(f.gt);
  }
  return clip;
}

ClipLoader::ClipLoader(const DatasetIndex& index, const LoaderOptions& options) : index_(index), options_(options) {
  PONY_CHECK(options.frames >= 1, "clip loader: frames must be at least 1, got ", options.frames);
  PONY_CHECK(options.stride >= 0, "clip loader: stride must be >= 0, got ", options.stride);
  PONY_CHECK(options.threads >= 0 && options.threads <= 64, "clip loader: threads must be in [0, 64], got ",
             options.threads);
  PONY_CHECK(options.image_size >= 0, "clip loader: image_size must be >= 0, got ", options.image_size);
  PONY_CHECK(options_.image_size > 0 || index.image_size > 0, "clip loader: no image size (dataset ",
             index.root.string(), " has none and the options give none)");
  options_.prefetch = std::max(1, options_.prefetch);
  samples_ = enumerate_samples(index_, options_.frames, effective_stride(options_));
  PONY_CHECK(!samples_.empty(), "clip loader: dataset ", (index.root / index.split).string(), " has no samples");
  for (int i = 0; i < options_.threads; ++i) threads_.emplace_back([this] { worker(); });
}

ClipLoader::~ClipLoader() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    stop_ = true;
  }
  work_cv_.notify_all();
  ready_cv_.notify_all();
  for (auto& t : threads_) t.join();
}

std::vector<size_t> ClipLoader::epoch_order(uint64_t epoch) const {
  std::vector<size_t> order(samples_.size());
  std::iota(order.begin(), order.end(), size_t(0));
  if (!options_.shuffle) return order;
  SplitMix rng{splitmix64(options_.seed) ^ splitmix64(epoch + 0x5EEDull)};
  for (size_t i = order.size(); i > 1; --i) std::swap(order[i - 1], order[rng() % i]);
  return order;
}

bool ClipLoader::flip_at(uint64_t epoch, size_t position) const {
  if (!options_.flip) return false;
  const uint64_t h = splitmix64(splitmix64(splitmix64(options_.seed ^ 0xF11Bull) ^ epoch) ^ position);
  return (h >> 63) != 0;
}

Clip ClipLoader::get(size_t i) const {
  PONY_CHECK(i < samples_.size(), "clip loader: sample ", i, " out of range (", samples_.size(), " samples)");
  return load_clip(index_, samples_[i], options_, false);
}

Clip ClipLoader::load_ticket(uint64_t ticket, const std::vector<size_t>& order) const {
  const uint64_t epoch = ticket / samples_.size();
  const size_t position = size_t(ticket % samples_.size());
  Clip clip = load_clip(index_, samples_[order[position]], options_, flip_at(epoch, position));
  clip.epoch = epoch;
  clip.position = position;
  return clip;
}

std::shared_ptr<const std::vector<size_t>> ClipLoader::order_locked(uint64_t epoch) {
  auto it = orders_.find(epoch);
  if (it == orders_.end()) {
    it = orders_.emplace(epoch, std::make_shared<const std::vector<size_t>>(epoch_order(epoch))).first;
  }
  auto order = it->second;
  drop_finished_orders_locked();
  return order;
}

void ClipLoader::drop_finished_orders_locked() {
  // Epochs that next() has finished are not needed any more.
  const uint64_t done = delivered_ / samples_.size();
  while (!orders_.empty() && orders_.begin()->first < done) orders_.erase(orders_.begin());
}

void ClipLoader::worker() {
  for (;;) {
    uint64_t ticket;
    std::shared_ptr<const std::vector<size_t>> order;
    {
      std::unique_lock<std::mutex> lock(mutex_);
      work_cv_.wait(lock, [&] { return stop_ || claimed_ < delivered_ + uint64_t(options_.prefetch); });
      if (stop_) return;
      ticket = claimed_++;
      order = order_locked(ticket / samples_.size());
    }
    Result result;
    try {
      result.clip = load_ticket(ticket, *order);
    } catch (...) {
      result.error = std::current_exception();
    }
    {
      std::lock_guard<std::mutex> lock(mutex_);
      if (ticket >= delivered_) ready_.emplace(ticket, std::move(result));  // else skip() passed it
    }
    ready_cv_.notify_all();
  }
}

void ClipLoader::skip(uint64_t n) {
  if (n == 0) return;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    delivered_ += n;
    claimed_ = std::max(claimed_, delivered_);
    // Clips loaded ahead for skipped tickets are dropped; those in flight are dropped by their worker.
    ready_.erase(ready_.begin(), ready_.lower_bound(delivered_));
    drop_finished_orders_locked();
  }
  work_cv_.notify_all();
}

namespace {
[[noreturn]] void rethrow_as_error(const std::exception_ptr& error) {
  try {
    std::rethrow_exception(error);
  } catch (const Error&) {
    throw;
  } catch (const std::exception& e) {
    throw Error(std::string("clip loader: ") + e.what());
  } catch (...) {
    throw Error("clip loader: unknown exception while loading a clip");
  }
}
}  // namespace

Clip ClipLoader::next() {
  if (threads_.empty()) {
    const uint64_t ticket = delivered_++;
    std::shared_ptr<const std::vector<size_t>> order;
    {
      std::lock_guard<std::mutex> lock(mutex_);
      order = order_locked(ticket / samples_.size());
    }
    try {
      return load_ticket(ticket, *order);
    } catch (...) {
      rethrow_as_error(std::current_exception());
    }
  }
  Result result;
  {
    std::unique_lock<std::mutex> lock(mutex_);
    ready_cv_.wait(lock, [&] { return ready_.count(delivered_) > 0; });
    auto it = ready_.find(delivered_);
    result = std::move(it->second);
    ready_.erase(it);
    ++delivered_;
  }
  work_cv_.notify_all();
  if (result.error) rethrow_as_error(result.error);
  return std::move(*result.clip);
}

}  // namespace pony::data
