// fuzz_psa.cpp: fuzz target for the PSA animation parser (parse_psa on a buffer). On success:
// states.size() = frames * bones, every state finite with a unit quaternion, a positive finite
// frame length. pony::Error is the only acceptable failure. Built plain (CTest driver) or with
// -DPONY_LIBFUZZER; see fuzz_common.h.
#include <cmath>

#include "autodiff/error.h"
#include "core/zeroad/psa.h"
#include "fuzz_common.h"
#include "../core_zeroad/test_bytes.h"

using pony::fuzz::violated;

namespace {

void check(const pony::data::PsaAnimation& a) {
  if (a.num_bones < 0 || a.num_frames < 0 || a.states.size() != size_t(a.num_bones) * size_t(a.num_frames))
    violated("fuzz_psa", "state count disagrees with frames * bones");
  if (!(std::isfinite(a.frame_ms) && a.frame_ms > 0)) violated("fuzz_psa", "bad frame length accepted");
  for (const auto& s : a.states) {
    for (float t : s.t)
      if (!std::isfinite(t)) violated("fuzz_psa", "non-finite translation");
    const double n = std::sqrt(double(s.q[0]) * s.q[0] + double(s.q[1]) * s.q[1] + double(s.q[2]) * s.q[2] +
                               double(s.q[3]) * s.q[3]);
    if (!(std::fabs(n - 1) < 1e-4)) violated("fuzz_psa", "rotation not unit");
  }
}

bool fuzz_one(const uint8_t* data, size_t size) {
  try {
    check(pony::data::parse_psa(data, size, "fuzz.psa"));
    return true;
  } catch (const pony::Error&) {
    return false;
  }
}

}  // namespace

PONY_FUZZ_LIBFUZZER_ENTRY(fuzz_one)

#ifndef PONY_LIBFUZZER
namespace {

pony::fuzz::Bytes psa(const std::string& name, uint32_t bones, uint32_t frames) {
  pony::data::test::Bytes d;
  d.str("PSSA");
  d.u32(1);
  d.u32(0);
  d.u32(uint32_t(name.size()));
  d.str(name);
  d.f32(1000.0f / 30);
  d.u32(bones);
  d.u32(frames);
  for (uint32_t f = 0; f < frames; ++f)
    for (uint32_t b = 0; b < bones; ++b) {
      d.f32(float(b)), d.f32(0.1f * f), d.f32(0);
      d.f32(0), d.f32(0.8f), d.f32(0), d.f32(0.6f);
    }
  d.put_u32(8, uint32_t(d.b.size() - 12));
  return d.b;
}

std::vector<pony::fuzz::Bytes> seeds() { return {psa("walk.dae", 2, 3), psa("", 0, 0), psa("x", 5, 1), psa("", 1, 4)}; }

}  // namespace

int main(int argc, char** argv) {
  return pony::fuzz::fuzz_main(argc, argv, {"fuzz_psa", ".psa", fuzz_one, seeds, {"PSSA", "\x01\0\0\0"}});
}
#endif
