// fuzz_ground_truth.cpp: fuzz target for the _gt.json reader (read_ground_truth, through a
// scratch file). On success ground_truth_to_json's text reads back to the same record.
// pony::Error is the only acceptable failure (a JSON library exception escaping is a bug).
// Built plain (CTest driver) or with -DPONY_LIBFUZZER; see fuzz_common.h.
#include "autodiff/error.h"
#include "core/data/dataset_format.h"
#include "fuzz_common.h"

using pony::fuzz::violated;

namespace {

bool fuzz_one(const uint8_t* data, size_t size) {
  const auto path = pony::fuzz::write_scratch("000001_gt.json", data, size);
  try {
    const pony::data::GroundTruth gt = pony::data::read_ground_truth(path);
    const std::string text = pony::data::ground_truth_to_json(gt);
    const auto again =
        pony::fuzz::write_scratch("000002_gt.json", reinterpret_cast<const uint8_t*>(text.data()), text.size());
    const pony::data::GroundTruth back = pony::data::read_ground_truth(again);
    if (pony::data::ground_truth_to_json(back) != text) violated("fuzz_ground_truth", "ground truth does not round trip");
    return true;
  } catch (const pony::Error&) {
    return false;
  }
}

}  // namespace

PONY_FUZZ_LIBFUZZER_ENTRY(fuzz_one)

#ifndef PONY_LIBFUZZER
namespace {

std::vector<pony::fuzz::Bytes> seeds() {
  std::vector<pony::fuzz::Bytes> out;
  pony::data::GroundTruth gt;
  gt.asset = "horse";
  gt.species = "horse";
  gt.clip = "walk";
  gt.frame = 12;
  for (int i = 0; i < 16; ++i) gt.w2c[size_t(i)] = i % 5 == 0 ? 1 : 0.125 * i;
  for (size_t k = 0; k < pony::data::kNumKeypoints; ++k) {
    gt.keypoints_2d.push_back({10.5 + double(k), 20.0 - double(k), double(k % 2)});
    gt.keypoints_3d.push_back({0.1 * double(k), -0.2, 1.5});
  }
  gt.bones.push_back({"root", -1, gt.w2c});
  gt.bones.push_back({"spine", 0, gt.w2c});
  const std::string a = pony::data::ground_truth_to_json(gt);
  out.emplace_back(a.begin(), a.end());
  gt.bones.clear();
  gt.image_size = 64;
  gt.fov_y_deg = 40;
  const std::string b = pony::data::ground_truth_to_json(gt);
  out.emplace_back(b.begin(), b.end());
  return out;
}

}  // namespace

int main(int argc, char** argv) {
  return pony::fuzz::fuzz_main(argc, argv,
                               {"fuzz_ground_truth", ".json", fuzz_one, seeds,
                                {"\"bones\":", "\"world\":", "\"parent\":", "\"camera\":", "\"w2c\":", "[", "]", "{}",
                                 "null", "true", "\"\\u0000\"", "\"\\ud800\"", "1e999", "[[[[[[[["}});
}
#endif
