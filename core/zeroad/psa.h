// psa.h: 0 A.D.'s animation format PSA ("PSSA", version 1, little endian; layout in DATA.md):
// per frame, the model-space state (translation, quaternion xyzw) of every bone, in the bone
// order of the skeleton's <standard_skeleton>. Shape: states [num_frames * num_bones], frame-major.
#pragma once
#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "core/data/animal_rig.h"

namespace pony::data {

struct PsaAnimation {
  std::string name;       // as stored (often empty or the .dae name)
  float frame_ms = 0;     // time between frames
  int num_bones = 0;
  int num_frames = 0;
  std::vector<RigidTransform> states;
};

// Throws pony::Error naming `label` and the byte offset for a bad magic or version, a data size
// that disagrees with the file size, counts larger than the bytes left, a frame length that is not
// positive and finite, or non-finite / non-unit bone states.
PsaAnimation parse_psa(const uint8_t* data, size_t size, const std::string& label);
PsaAnimation read_psa(const std::filesystem::path& path);
// Only the header (name, frame length, counts), for listing clips without reading the frames.
PsaAnimation read_psa_header(const std::filesystem::path& path);

}  // namespace pony::data
