# tests/nn_layers: the nn layers. Unit tests in the float build (shapes, layouts, masks, fused vs
# unfused, dropout) and a small driver that prints the transformer_fwd_bwd figure (not a test).
# The layers' gradient-check cases run in the `gradcheck` test (pony gradcheck links them).
if(NOT TARGET GTest::gtest_main)
  find_package(GTest REQUIRED)
endif()
include(GoogleTest)

add_executable(nn_layers_tests layers_test.cpp fused_test.cpp)
target_link_libraries(nn_layers_tests PRIVATE pony_nn GTest::gtest_main)
gtest_discover_tests(nn_layers_tests TEST_PREFIX "nn_layers." DISCOVERY_TIMEOUT 60)

add_executable(nn_layers_bench bench_main.cpp)
target_link_libraries(nn_layers_bench PRIVATE pony_nn)

foreach(t IN ITEMS nn_layers_tests nn_layers_bench)
  target_compile_options(${t} PRIVATE -Wall -Wextra -Wno-unused-parameter)
  if(PONY_NATIVE)
    target_compile_options(${t} PRIVATE -march=native)
  endif()
endforeach()
