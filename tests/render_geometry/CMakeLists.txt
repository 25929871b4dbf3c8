# tests/render_geometry: unit tests of the geometry half of render/ (tet grid, DMTet, normals,
# skeleton, skinning, exporters). Its gradient-check cases run in the `gradcheck` test.
find_package(Eigen3 3.3 REQUIRED NO_MODULE)  # Eigen for plain reference computations, ceres/jet.h (header only)

pony_add_gtest(test_render_geometry SOURCES test_tetgrid.cpp test_dmtet.cpp test_skeleton.cpp test_skinning.cpp
  test_export.cpp test_sdf_field.cpp
  LIBS pony_render_f64 Eigen3::Eigen TinyGLTF::TinyGLTF)


# Stand-alone runner of the dmtet_64 / dmtet_128 benchmark bodies (not a test).
add_executable(bench_dmtet bench_dmtet_main.cpp)
target_link_libraries(bench_dmtet PRIVATE pony_render)
if(PONY_NATIVE)
  target_compile_options(bench_dmtet PRIVATE -march=native)
endif()

# Writes a demo .glb/.ply/.obj of the export path; with Blender installed, a test imports the
# .glb headless and compares Blender's skinned vertices with our LBS (blender_check.py).
add_executable(export_demo export_demo.cpp)
target_link_libraries(export_demo PRIVATE pony_render nlohmann_json::nlohmann_json)
find_program(PONY_BLENDER blender)
if(PONY_BLENDER)
  add_test(NAME render_geometry_blender_import
    COMMAND bash -c "$<TARGET_FILE:export_demo> ${CMAKE_CURRENT_BINARY_DIR}/blender_demo 64 24 24 && ${PONY_BLENDER} --background --factory-startup --python-exit-code 1 --python ${CMAKE_CURRENT_SOURCE_DIR}/blender_check.py -- ${CMAKE_CURRENT_BINARY_DIR}/blender_demo.glb ${CMAKE_CURRENT_BINARY_DIR}/blender_demo_expected.json")
  set_tests_properties(render_geometry_blender_import PROPERTIES TIMEOUT 300)
endif()
