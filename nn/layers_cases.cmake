# Gradient-check cases of the nn layers: double precision only (like pony_autodiff_cases).
# Included by nn/CMakeLists.txt after pony_add_library(nn ...), so pony_nn_f64 exists.
add_library(pony_nn_cases STATIC ${CMAKE_CURRENT_LIST_DIR}/cases/layer_cases.cpp
  ${CMAKE_CURRENT_LIST_DIR}/cases/kink_distance.cpp)
target_link_libraries(pony_nn_cases PUBLIC pony_nn_f64 pony_autodiff_cases)
if(PONY_NATIVE)
  target_compile_options(pony_nn_cases PRIVATE -march=native)
endif()
