# core/infer: inference from a trained model (issue 8, REFERENCE.md section 12): the mean shape
# and any rest mesh rigged, posed and exported, sampled motions as JSON + animated glTF
# (motion_export, `pony sample`), and one image -> reconstruction, texture fine-tuning, sampled
# motion, glb/mp4/PNGs (animate, video_writer: `pony animate`). Float only (no tape ops of its own).
pony_core_add_library(infer
  SOURCES motion_export.cpp animate.cpp video_writer.cpp
  DEPS pony_train pony_model pony_data pony_render pony_nn
  PUBLIC_LIBS opencv_core opencv_imgproc opencv_videoio
  PRIVATE_LIBS nlohmann_json::nlohmann_json)
