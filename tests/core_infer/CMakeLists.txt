# tests/core_infer: inference from a trained model (core/infer): the mean shape rigged and posed,
# angles JSON, `pony sample`'s files (tiny models with random weights, saved and loaded through
# the checkpoint code), and the CLI path (cli_sample.sh, with checkpoints from
# core_infer_make_checkpoints).
pony_add_gtest(test_core_infer SOURCES motion_export_test.cpp
  LIBS pony_infer pony_train TinyGLTF::TinyGLTF nlohmann_json::nlohmann_json)

add_executable(core_infer_make_checkpoints make_checkpoints.cpp)
target_link_libraries(core_infer_make_checkpoints PRIVATE pony_train)
add_test(NAME core_infer.cli_sample
  COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli_sample.sh $<TARGET_FILE:pony> $<TARGET_FILE:core_infer_make_checkpoints>
          ${CMAKE_CURRENT_BINARY_DIR}/cli_sample_work)
set_tests_properties(core_infer.cli_sample PROPERTIES ENVIRONMENT "${PONY_TEST_ENV}" TIMEOUT 120)
