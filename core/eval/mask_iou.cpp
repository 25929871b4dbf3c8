// mask_iou.cpp: mask IoU (mask_iou.h).
#include "core/eval/mask_iou.h"

#include <opencv2/core.hpp>

#include "autodiff/error.h"
#include "core/eval/mesh_camera.h"

namespace pony::eval {

double mask_iou(const cv::Mat& predicted, const cv::Mat& truth, const char* what) {
  PONY_CHECK(!predicted.empty() && !truth.empty(), what, ": ", predicted.empty() ? "predicted" : "ground-truth",
             " mask is missing (empty image)");
  PONY_CHECK(predicted.type() == CV_8UC1 && truth.type() == CV_8UC1, what,
             ": masks must be 8-bit single-channel (CV_8UC1), got types ", predicted.type(), " and ", truth.type());
  PONY_CHECK(predicted.size() == truth.size(), what, ": predicted mask is ", predicted.cols, "x", predicted.rows,
             " but the ground-truth mask is ", truth.cols, "x", truth.rows);
  int64_t inter = 0, uni = 0;
  for (int j = 0; j < truth.rows; ++j) {
    const uint8_t* p = predicted.ptr<uint8_t>(j);
    const uint8_t* g = truth.ptr<uint8_t>(j);
    for (int i = 0; i < truth.cols; ++i) {
      const bool a = p[i] > data::kMaskForegroundByte, b = g[i] > data::kMaskForegroundByte;
      inter += a && b;
      uni += a || b;
    }
  }
  PONY_CHECK(uni > 0, what, ": neither mask has a pixel above ", data::kMaskForegroundByte,
             " (IoU undefined for two empty masks)");
  return double(inter) / double(uni);
}

MaskIouResult mean_mask_iou(const std::vector<FramePrediction>& predictions, const std::vector<FrameTruth>& truths,
                            const MaskIouOptions& options) {
  check_aligned(predictions, truths, "mean_mask_iou");
  PONY_CHECK(!truths.empty(), "mean_mask_iou: no frames");
  MaskIouResult r;
  double sum = 0;
  for (size_t i = 0; i < truths.size(); ++i) {
    const FramePrediction& p = predictions[i];
    const FrameTruth& t = truths[i];
    const std::string key = frame_key(t.sequence, t.frame);
    PONY_CHECK(cv::countNonZero(t.mask > data::kMaskForegroundByte) > 0, "mean_mask_iou: ground-truth mask ",
               t.mask_path.string(), " of frame ", key, " has no foreground pixel (> ", data::kMaskForegroundByte, ")");
    cv::Mat mask = p.mask;
    if (mask.empty()) {
      check_prediction(p, "mean_mask_iou", false);
      PONY_CHECK(p.image_size == t.mask.cols && p.image_size == t.mask.rows, "mean_mask_iou: prediction ", key,
                 " has image_size ", p.image_size, " but the ground-truth mask is ", t.mask.cols, "x", t.mask.rows);
      mask = MeshCamera(p.vertices_cam, p.faces, p.fov_y_deg, p.image_size).coverage_mask(options.spp);
      ++r.rendered;
    }
    const std::string what = "mean_mask_iou: frame " + key;
    const double iou = mask_iou(mask, t.mask, what.c_str());
    r.per_frame.push_back(iou);
    sum += iou;
  }
  r.frames = int(truths.size());
  r.mean = sum / r.frames;
  return r;
}

}  // namespace pony::eval
