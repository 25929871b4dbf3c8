# Gradient-check cases of the geometry half of render/ (DMTet, normals, skinning, SDF-field
# pieces): double precision only. Include this file from render/CMakeLists.txt after
# pony_add_library(render ...), because it links pony_render_f64.
add_library(pony_render_geometry_cases STATIC ${CMAKE_CURRENT_LIST_DIR}/cases/geometry_cases.cpp)
target_link_libraries(pony_render_geometry_cases PUBLIC pony_render_f64 pony_autodiff_cases)
if(PONY_NATIVE)
  target_compile_options(pony_render_geometry_cases PRIVATE -march=native)
endif()
