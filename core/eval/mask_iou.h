// mask_iou.h: mask IoU between the prediction's rendered mask and the ground-truth mask.
//
// Definition: both masks are 8-bit coverage images binarised the same way, foreground where the
// byte is > data::kMaskForegroundByte (229, DATA.md's 0.9). A prediction without a mask is
// rendered here by ray casting its mesh (MeshCamera::coverage_mask with `spp` x `spp` samples
// per pixel, the synthetic renderer's default 3). Frame IoU = |P and G| / |P or G|; the metric is
// the unweighted mean over frames.
#pragma once
#include <vector>

#include <opencv2/core.hpp>

#include "core/eval/eval_types.h"

namespace pony::eval {

// IoU of two CV_8UC1 masks of the same size. Throws pony::Error naming `what` when a mask is
// missing, not 8-bit single-channel, the sizes differ, or neither mask has foreground (IoU undefined).
double mask_iou(const cv::Mat& predicted, const cv::Mat& truth, const char* what = "mask_iou");

struct MaskIouOptions {
  int spp = 3;  // samples per pixel axis when a prediction has no mask
};

struct MaskIouResult {
  double mean = 0;
  std::vector<double> per_frame;  // in the truths' order
  int frames = 0;
  int rendered = 0;  // frames whose mask was rendered here (prediction without a mask)
};

// predictions[i] must be truths[i]'s frame (check_aligned). Throws pony::Error naming the frame
// when its ground-truth mask is empty (no foreground) or sizes disagree.
MaskIouResult mean_mask_iou(const std::vector<FramePrediction>& predictions, const std::vector<FrameTruth>& truths,
                            const MaskIouOptions& options = {});

}  // namespace pony::eval
