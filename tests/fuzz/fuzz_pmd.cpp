// fuzz_pmd.cpp: fuzz target for the PMD mesh parser (parse_pmd on a buffer). On success the
// documented guarantees are re-checked: array sizes agree with the counts, face indices < V, bone
// ids < bone count or 255, values finite, quaternions unit. pony::Error is the only acceptable
// failure. Built plain (CTest driver) or with -DPONY_LIBFUZZER; see fuzz_common.h.
#include <cmath>

#include "autodiff/error.h"
#include "core/zeroad/pmd.h"
#include "fuzz_common.h"
#include "../core_zeroad/test_bytes.h"

using pony::fuzz::violated;

namespace {

void check(const pony::data::PmdMesh& m) {
  const int64_t V = m.num_vertices();
  if (m.positions.size() != size_t(3 * V) || m.normals.size() != size_t(3 * V) ||
      m.uvs.size() != size_t(V) * 2 * size_t(m.num_uv_sets) || m.bone_ids.size() != size_t(V) ||
      m.weights.size() != size_t(V) || m.faces.size() % 3 != 0)
    violated("fuzz_pmd", "array sizes disagree");
  for (int32_t f : m.faces)
    if (f < 0 || f >= V) violated("fuzz_pmd", "face index out of range");
  for (const auto& ids : m.bone_ids)
    for (uint8_t id : ids)
      if (id != 255 && id >= m.bones.size()) violated("fuzz_pmd", "bone id out of range");
  for (float x : m.positions)
    if (!std::isfinite(x)) violated("fuzz_pmd", "non-finite position");
  for (const auto& b : m.bones) {
    const double n = std::sqrt(double(b.q[0]) * b.q[0] + double(b.q[1]) * b.q[1] + double(b.q[2]) * b.q[2] +
                               double(b.q[3]) * b.q[3]);
    if (!(std::fabs(n - 1) < 1e-4)) violated("fuzz_pmd", "bone rotation not unit");
  }
  for (const auto& p : m.prop_points)
    if (p.bone < -1 || p.bone >= int(m.bones.size())) violated("fuzz_pmd", "prop point bone out of range");
}

bool fuzz_one(const uint8_t* data, size_t size) {
  try {
    check(pony::data::parse_pmd(data, size, "fuzz.pmd"));
    return true;
  } catch (const pony::Error&) {
    return false;
  }
}

}  // namespace

PONY_FUZZ_LIBFUZZER_ENTRY(fuzz_one)

#ifndef PONY_LIBFUZZER
namespace {

// A PMD with V vertices (uv_sets UV sets), one face per three vertices, `bones` bones and `props`
// prop points.
pony::fuzz::Bytes pmd(uint32_t V, uint32_t uv_sets, uint32_t bones, uint32_t props) {
  pony::data::test::Bytes d;
  d.str("PSMD");
  d.u32(4);
  d.u32(0);
  d.u32(V);
  d.u32(uv_sets);
  for (uint32_t v = 0; v < V; ++v) {
    d.f32(float(v)), d.f32(0.5f * v), d.f32(-1.0f);
    d.f32(0), d.f32(1), d.f32(0);
    for (uint32_t k = 0; k < 2 * uv_sets; ++k) d.f32(0.125f * k);
    d.u8(bones ? uint8_t(v % bones) : 255), d.u8(255), d.u8(255), d.u8(255);
    d.f32(1), d.f32(0), d.f32(0), d.f32(0);
  }
  d.u32(V / 3);
  for (uint32_t f = 0; f < V / 3; ++f) d.u16(uint16_t(3 * f)), d.u16(uint16_t(3 * f + 1)), d.u16(uint16_t(3 * f + 2));
  d.u32(bones);
  for (uint32_t b = 0; b < bones; ++b) {
    d.f32(float(b)), d.f32(1), d.f32(0);
    d.f32(0), d.f32(0), d.f32(0.6f), d.f32(0.8f);
  }
  d.u32(props);
  for (uint32_t p = 0; p < props; ++p) {
    d.u32(4);
    d.str("prop");
    d.f32(0), d.f32(0), d.f32(1);
    d.f32(0), d.f32(0), d.f32(0), d.f32(1);
    d.u8(bones ? uint8_t(p % bones) : 255);
  }
  d.put_u32(8, uint32_t(d.b.size() - 12));
  return d.b;
}

std::vector<pony::fuzz::Bytes> seeds() { return {pmd(3, 1, 2, 1), pmd(0, 0, 0, 0), pmd(6, 2, 3, 2), pmd(4, 0, 1, 0)}; }

}  // namespace

int main(int argc, char** argv) {
  return pony::fuzz::fuzz_main(argc, argv,
                               {"fuzz_pmd", ".pmd", fuzz_one, seeds, {"PSMD", "\x04\0\0\0", "\xff"}});
}
#endif
