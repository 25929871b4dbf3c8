# core/eval: the metrics of `pony eval` (issue 7, REFERENCE.md section 11) over plain prediction
# records, so they can be tested before the model exists: mask IoU, keypoint-transfer PCK, the
# velocity error after a fitted joints-to-keypoints map, 3D keypoint error after similarity
# alignment, azimuth error, metrics.json, and the motion chamfer distance and DIS motion strength
# over keypoint sequences and frames. Float only (no tape ops).
pony_core_add_library(eval
  SOURCES eval_types.cpp mesh_camera.cpp mask_iou.cpp keypoint_transfer.cpp keypoint_regressor.cpp
          motion_metrics.cpp azimuth.cpp metrics_json.cpp motion_chamfer.cpp motion_strength.cpp
          angle_stats.cpp
  DEPS pony_data
  PUBLIC_LIBS embree Eigen3::Eigen opencv_core opencv_imgproc opencv_video
  PRIVATE_LIBS nlohmann_json::nlohmann_json)
# GCC 12 reports false -Wmaybe-uninitialized warnings inside Eigen's AVX-512 kernels; they drown
# the build log, so they are silenced for this library only.
target_compile_options(pony_eval PRIVATE -Wno-maybe-uninitialized -Wno-uninitialized)
# pony eval --motion (motion_eval.h) samples, poses and renders with the assembled model, so it
# sits above core/train (which itself uses pony_eval) in a library of its own.
pony_core_add_library(eval_motion
  SOURCES motion_eval.cpp
  DEPS pony_eval pony_train pony_model pony_data
  PRIVATE_LIBS nlohmann_json::nlohmann_json)
target_compile_options(pony_eval_motion PRIVATE -Wno-maybe-uninitialized -Wno-uninitialized)
