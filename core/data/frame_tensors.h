// frame_tensors.h: one dataset frame -> the float tensors the model trains on (REFERENCE 1.2).
//
// Shapes (S = the loader's image size, row-major, channel fastest):
//   rgb   [S,S,3]  in [0,1]; bilinear resize when the crop is not S (INTER_LINEAR up, INTER_AREA
//                  down; PIL's antialiased bilinear, which the reference uses, differs slightly
//                  when downscaling; the released crops are already 256)
//   mask  [S,S]    byte / 255 of the mask (R channel when the PNG is colour), nearest resize with
//                  PIL's pixel-centre rule; the model thresholds it at > 0.9
//   dt    [S,S,2]  channel 0 dt_in: for pixels whose mask byte is 255, the Euclidean distance to
//                  the nearest pixel that is not 255; channel 1 dt_out: for pixels whose byte is 0,
//                  the distance to the nearest non-zero pixel (OpenCV DIST_L2, DIST_MASK_PRECISE,
//                  on the resized mask). In pixels: NOT divided by S (the model divides by 256).
//   valid [S,S]    1 where the crop pixel lay inside the video frame shrunk by 2% of the crop
//                  size, from the box, exactly as the reference's get_valid_mask (integer box,
//                  torch "nearest" resize)
//   feat  [S,S,16] byte / 255 of the feat16 tiles, each tile resized bilinearly to S x S
//                  (cv::resize INTER_LINEAR = torch bilinear, align_corners=false); empty when the
//                  frame has no feat16 file or features are not requested
// Flip (horizontal, in place): every map mirrored (x -> S-1-x); box crop_x0 -> full_w - x0 - w;
// ground-truth keypoints_2d u -> S - u with left_* and right_* entries swapped. keypoints_3d,
// bones and the camera are left as they are (they describe the unflipped scene).
#pragma once
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "core/data/dataset_format.h"
#include "core/data/dataset_scan.h"

namespace pony::data {

// The box of a frame without a box file (REFERENCE 1.1): [0, 100, 100, 512, 512, 1920, 1080, 0].
BoxRecord default_box();
// Throws pony::Error naming `file` when crop_w, crop_h, full_w or full_h is below 1 (after the
// truncation to integers the valid mask uses).
void check_box(const BoxRecord& box, const std::filesystem::path& file);

// The mask's first channel as CV_8UC1 (grey PNG as is; R of a colour PNG, like the reference's
// PIL RGB conversion). Throws pony::Error naming the file when it is missing or undecodable.
cv::Mat read_mask_channel(const std::filesystem::path& path);

struct FrameTensors {
  std::string id;
  int size = 0;
  std::vector<float> rgb, mask, dt, valid, feat;  // shapes above
  BoxRecord box;
  std::optional<GroundTruth> gt;  // keypoints_2d in the S x S grid (image_size = S), the rest as read
};

struct FrameLoadOptions {
  int image_size = 256;
  bool features = true;      // decode _feat16.png when the frame has one
  bool ground_truth = true;  // read _gt.json when the frame has one
};

// Reads and converts one frame. Throws pony::Error naming the file on any read problem.
FrameTensors load_frame(const FrameFiles& files, const FrameLoadOptions& options);
void flip_frame(FrameTensors& frame);

// The building blocks, exposed for tests.
// PIL NEAREST: source index floor((dst + 0.5) * in / out).
cv::Mat resize_mask_nearest(const cv::Mat& mask_u8, int size);
// mask_u8: CV_8UC1 S x S; out: [S,S,2] as above.
void distance_transforms(const cv::Mat& mask_u8, float* out);
std::vector<float> valid_mask(const BoxRecord& box, int size);
// tiles: CV_8UC3 (RGB order) h x 6h; returns [S,S,16].
std::vector<float> resize_features(const cv::Mat& tiles, int size);
// keypoints_2d u -> size - u, left_*/right_* swapped.
void flip_ground_truth(GroundTruth& gt, int size);
// Mirrors an [S,S,C] map in place.
void flip_map(std::vector<float>& map, int size, int channels);

}  // namespace pony::data
