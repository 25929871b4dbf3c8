# tests/bad_input: the CLI refuses bad input cleanly (bad_input.sh drives `pony` on corrupt,
# truncated and absurd files made from bad_input_make_inputs' valid ones: status 2, a message
# naming the file, no hang, no output left behind), and RunConfig's JSON errors through the
# library (run_config_errors_test.cpp; `pony train` does not exist yet).
find_package(OpenCV REQUIRED COMPONENTS core imgproc imgcodecs videoio)
add_executable(bad_input_make_inputs make_inputs.cpp)
target_link_libraries(bad_input_make_inputs PRIVATE pony_nn opencv_core opencv_imgproc opencv_imgcodecs opencv_videoio)
add_test(NAME bad_input.cli
  COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/bad_input.sh $<TARGET_FILE:pony> $<TARGET_FILE:bad_input_make_inputs>
          ${CMAKE_CURRENT_BINARY_DIR}/work)
set_tests_properties(bad_input.cli PROPERTIES TIMEOUT 300 ENVIRONMENT "${PONY_TEST_ENV}")

pony_add_gtest(bad_input_config SOURCES run_config_errors_test.cpp LIBS pony_config)
