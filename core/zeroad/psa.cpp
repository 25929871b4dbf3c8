// psa.cpp: the PSA reader of psa.h.
#include "core/zeroad/psa.h"

#include <cmath>

#include "autodiff/error.h"
#include "core/zeroad/byte_reader.h"

namespace pony::data {
namespace {

PsaAnimation parse(const uint8_t* data, size_t size, const std::string& label, bool frames) {
  ByteReader in(data, size, label);
  PsaAnimation anim;
  if (in.bytes(4, "magic") != "PSSA") in.fail_at(0, "bad magic (expected \"PSSA\")");
  const uint32_t version = in.u32("version");
  if (version != 1) in.fail_at(4, "unsupported version " + std::to_string(version) + " (expected 1)");
  const uint32_t data_size = in.u32("data size");
  if (frames && uint64_t(data_size) != uint64_t(in.remaining()))
    in.fail_at(8, "data size " + std::to_string(data_size) + " disagrees with the " + std::to_string(in.remaining()) +
                      " bytes after the header");
  const uint32_t name_length = in.u32("name length");
  anim.name = in.bytes(name_length, "name");
  const size_t frame_at = in.offset();
  anim.frame_ms = in.f32("frame length");
  if (!(std::isfinite(anim.frame_ms) && anim.frame_ms > 0))
    in.fail_at(frame_at, "frame length " + std::to_string(anim.frame_ms) + " is not a positive finite number of ms");
  const size_t bones_at = in.offset();
  const uint32_t num_bones = in.u32("bone count");
  if (num_bones > 254) in.fail_at(bones_at, "bone count " + std::to_string(num_bones) + " exceeds 254");
  const size_t frames_at = in.offset();
  const uint32_t num_frames = in.u32("frame count");
  // Counted as an int below; with zero bones no byte count bounds it.
  if (num_frames > uint32_t(INT32_MAX)) in.fail_at(frames_at, "frame count " + std::to_string(num_frames) + " exceeds 2^31 - 1");
  anim.num_bones = int(num_bones);
  anim.num_frames = int(num_frames);
  if (!frames) return anim;
  in.need(uint64_t(num_bones) * num_frames * 28, std::to_string(num_frames) + " frames of " + std::to_string(num_bones) + " bones");
  anim.states.resize(size_t(num_bones) * num_frames);
  // With zero bones there is nothing to read, but up to 2^31 empty frames to walk through.
  for (uint32_t f = 0; num_bones > 0 && f < num_frames; ++f)
    for (uint32_t b = 0; b < num_bones; ++b) {
      const std::string what = "frame " + std::to_string(f) + " bone " + std::to_string(b);
      RigidTransform& s = anim.states[size_t(f) * num_bones + b];
      for (int k = 0; k < 3; ++k) s.t[k] = in.finite_f32(what + " translation");
      const size_t q_at = in.offset();
      for (int k = 0; k < 4; ++k) s.q[k] = in.finite_f32(what + " rotation");
      const float n = std::sqrt(s.q[0] * s.q[0] + s.q[1] * s.q[1] + s.q[2] * s.q[2] + s.q[3] * s.q[3]);
      if (!(std::fabs(n - 1.0f) < 0.01f))
        in.fail_at(q_at, what + " rotation is not a unit quaternion (norm " + std::to_string(n) + ")");
      for (float& c : s.q) c /= n;
    }
  if (in.remaining() != 0) in.fail(std::to_string(in.remaining()) + " unexpected bytes after the frames");
  return anim;
}

}  // namespace

PsaAnimation parse_psa(const uint8_t* data, size_t size, const std::string& label) {
  return parse(data, size, label, true);
}

PsaAnimation read_psa(const std::filesystem::path& path) {
  const std::vector<uint8_t> bytes = read_file_bytes(path);
  return parse(bytes.data(), bytes.size(), path.string(), true);
}

PsaAnimation read_psa_header(const std::filesystem::path& path) {
  std::vector<uint8_t> bytes = read_file_bytes(path);
  return parse(bytes.data(), bytes.size(), path.string(), false);
}

}  // namespace pony::data
