# tests/core_infer_animate: `pony animate` (core/infer/animate.h, video_writer.h) on a tiny model
# with the motion VAE and random weights, animating a synthetic 64x64 image; the bad-input cases
# also run the pony binary (exit status 2 naming the file).
pony_add_gtest(test_core_infer_animate SOURCES animate_test.cpp
  LIBS pony_infer pony_train TinyGLTF::TinyGLTF nlohmann_json::nlohmann_json opencv_videoio opencv_imgcodecs)
target_compile_definitions(test_core_infer_animate PRIVATE PONY_BIN="$<TARGET_FILE:pony>")
add_dependencies(test_core_infer_animate pony)
