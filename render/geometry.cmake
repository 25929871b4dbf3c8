# Sources of the geometry half of render/ (DMTet, skeleton, skinning, exporters), listed here so
# that they can grow without touching the rasterizer's build lines. Included by
# render/CMakeLists.txt before pony_add_library(render ...).
set(PONY_GEOMETRY_SOURCES
  ${CMAKE_CURRENT_LIST_DIR}/tetgrid.cpp
  ${CMAKE_CURRENT_LIST_DIR}/dmtet.cpp
  ${CMAKE_CURRENT_LIST_DIR}/dmtet_bench.cpp
  ${CMAKE_CURRENT_LIST_DIR}/mesh_normals.cpp
  ${CMAKE_CURRENT_LIST_DIR}/mesh_topology.cpp
  ${CMAKE_CURRENT_LIST_DIR}/sdf_field.cpp
  ${CMAKE_CURRENT_LIST_DIR}/skeleton.cpp
  ${CMAKE_CURRENT_LIST_DIR}/skeleton_angles.cpp
  ${CMAKE_CURRENT_LIST_DIR}/skeleton_shapes.cpp
  ${CMAKE_CURRENT_LIST_DIR}/skinning.cpp
  ${CMAKE_CURRENT_LIST_DIR}/export_mesh.cpp
  ${CMAKE_CURRENT_LIST_DIR}/export_gltf.cpp)

# The exporters use OpenMesh (OBJ/PLY) and tinygltf (Debian ships it as a shared library, so
# TINYGLTF_IMPLEMENTATION is never defined here). Their imported targets are made global so that
# executables in other folders resolve them through pony_render's link interface.
find_package(OpenMesh REQUIRED)
find_package(TinyGLTF REQUIRED)
foreach(t IN ITEMS OpenMeshCore TinyGLTF::TinyGLTF)
  get_target_property(_pony_is_global ${t} IMPORTED_GLOBAL)
  if(NOT _pony_is_global)
    set_target_properties(${t} PROPERTIES IMPORTED_GLOBAL TRUE)
  endif()
endforeach()
# pony_render / pony_render_f64 do not exist yet at this point: link them at the end of the
# including directory (CMake >= 3.19).
cmake_language(DEFER CALL target_link_libraries pony_render PRIVATE OpenMeshCore TinyGLTF::TinyGLTF)
cmake_language(DEFER CALL target_link_libraries pony_render_f64 PRIVATE OpenMeshCore TinyGLTF::TinyGLTF)
