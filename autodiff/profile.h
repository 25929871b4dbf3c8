// profile.h: a per-part wall-time profile of a training step (forward, backward and optimizer),
// free when it is off.
//
// Parts are a small integer label (Part). PartScope sets the calling thread's current part for a
// scope; Tape::record stores that label in every node it appends, so the backward sweep knows
// which part each record belongs to. Nothing is timed unless a ProfileSession is open on the
// thread: with none, a PartScope is two thread-local stores and one predictable branch, and the
// backward sweep is the plain loop (one branch before it).
//
// With a session open, time is charged by marks: every part change (entering or leaving a
// PartScope, switch_to, a change of part between consecutive backward records) reads the clock
// once and charges the time since the previous mark to the part that was current. So the bins
// partition the session's interval exactly: nothing is lost and nothing counted twice, and the
// sum of all bins is the session's wall time. Inside Tape::backward the same parts are charged
// to the backward bins instead. Work that no scope names lands in Part::kOther.
//
// Profile state is per thread (the thread that records the tape and runs backward); ops that fan
// out to the thread pool are charged as the recording thread's wall time. This header is shared
// by the float and double builds (namespace pony, header-only: inline variables).
#pragma once
#include <array>
#include <chrono>
#include <cstdint>

namespace pony::profile {

enum class Part : uint8_t {
  kOther = 0,   // anything outside the scopes below (tape clear, zero_grad, stacking, vis)
  kEncoder,     // image encoder: tokens and global features
  kViewpoint,   // viewpoint hypotheses and their selection
  kSdf,         // SDF MLP on the tet grid, DMTet extraction, the eikonal term's SDF queries
  kDeform,      // instance deformation, skeleton, articulation network, LBS
  kRaster,      // projection, rasterization, soft silhouette, G-buffer interpolation
  kShading,     // texture / feature fields, light MLP, diffuse shading, compositing
  kLosses,      // compute_losses
  kOptimizer,   // Adam (and gradient clipping)
  kCount
};
inline constexpr int kParts = int(Part::kCount);

inline const char* part_name(Part p) {
  static constexpr const char* names[kParts] = {"other",  "encoder", "viewpoint", "sdf_dmtet", "deform_skin",
                                                "raster", "shading", "losses",    "optimizer"};
  const int i = int(p);
  return i >= 0 && i < kParts ? names[i] : "?";
}

// Accumulated nanoseconds per part, forward (everything outside Tape::backward) and backward.
struct StepProfile {
  std::array<int64_t, kParts> forward_ns{}, backward_ns{};

  int64_t total_ns() const {
    int64_t s = 0;
    for (int i = 0; i < kParts; ++i) s += forward_ns[size_t(i)] + backward_ns[size_t(i)];
    return s;
  }
  int64_t backward_total_ns() const {
    int64_t s = 0;
    for (int64_t v : backward_ns) s += v;
    return s;
  }
  double forward_ms(Part p) const { return double(forward_ns[size_t(p)]) * 1e-6; }
  double backward_ms(Part p) const { return double(backward_ns[size_t(p)]) * 1e-6; }
  StepProfile& operator+=(const StepProfile& o) {
    for (int i = 0; i < kParts; ++i) forward_ns[size_t(i)] += o.forward_ns[size_t(i)], backward_ns[size_t(i)] += o.backward_ns[size_t(i)];
    return *this;
  }
};

class ProfileSession;

namespace detail {
inline thread_local Part g_part = Part::kOther;
inline thread_local ProfileSession* g_session = nullptr;
inline int64_t now_ns() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::steady_clock::now().time_since_epoch())
      .count();
}
}  // namespace detail

inline Part current_part() { return detail::g_part; }

// Collects into `out` from construction until finish() (or destruction). Sessions do not nest:
// an inner one takes over and the outer one resumes (without the inner's time) when it ends.
class ProfileSession {
 public:
  explicit ProfileSession(StepProfile& out) : out_(out), prev_(detail::g_session), mark_(detail::now_ns()) {
    detail::g_session = this;
  }
  ~ProfileSession() { finish(); }
  ProfileSession(const ProfileSession&) = delete;
  ProfileSession& operator=(const ProfileSession&) = delete;

  // Charges the time since the last mark to the current part and stops collecting.
  void finish() {
    if (finished_) return;
    charge();
    finished_ = true;
    detail::g_session = prev_;
    if (prev_) prev_->mark_ = detail::now_ns();
  }
  // Charges the time since the last mark to the thread's current part (forward or backward bin).
  void charge() {
    const int64_t t = detail::now_ns();
    auto& bins = backward_ ? out_.backward_ns : out_.forward_ns;
    bins[size_t(detail::g_part)] += t - mark_;
    mark_ = t;
  }
  void set_backward(bool on) { backward_ = on; }

 private:
  StepProfile& out_;
  ProfileSession* prev_;
  int64_t mark_;
  bool backward_ = false;
  bool finished_ = false;
};

inline ProfileSession* active_session() { return detail::g_session; }

// Labels a scope with a part (nesting restores the enclosing part at the end).
class PartScope {
 public:
  explicit PartScope(Part p) : prev_(detail::g_part) { enter(p); }
  ~PartScope() { enter(prev_); }
  PartScope(const PartScope&) = delete;
  PartScope& operator=(const PartScope&) = delete;
  // Moves on to another part inside the same scope (the enclosing part still comes back at the end).
  void switch_to(Part p) { enter(p); }

 private:
  static void enter(Part p) {
    if (ProfileSession* s = detail::g_session) [[unlikely]]
      s->charge();
    detail::g_part = p;
  }
  Part prev_;
};

}  // namespace pony::profile
