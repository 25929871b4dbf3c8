# tests/core_eval_motion: `pony eval --motion` (core/eval/motion_*): the motion chamfer distance
# and DIS motion strength on hand-made keypoint sequences and frames, and the whole motion
# evaluation with a tiny-preset model holding a randomly initialised VAE on a tiny procedural dataset.
pony_add_gtest(test_core_eval_motion
  SOURCES motion_chamfer_test.cpp motion_strength_test.cpp motion_eval_test.cpp
  LIBS pony_eval_motion pony_synth nlohmann_json::nlohmann_json)
# GCC 12's false -Wmaybe-uninitialized inside Eigen's AVX-512 kernels (as for pony_eval).
target_compile_options(test_core_eval_motion PRIVATE -Wno-maybe-uninitialized -Wno-uninitialized)
add_test(NAME core_eval_motion_cli COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli_eval_motion.sh $<TARGET_FILE:pony>)
set_tests_properties(core_eval_motion_cli PROPERTIES ENVIRONMENT "${PONY_TEST_ENV}" TIMEOUT 300)
