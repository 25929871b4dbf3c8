# core/synth/procedural.cmake: the procedural quadrupeds (body, mesh, coat) and their gaits,
# appended to the one pony_synth library that core/synth/CMakeLists.txt defines.
list(APPEND PONY_SYNTH_SOURCES
  ${CMAKE_CURRENT_SOURCE_DIR}/procedural_animal.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/procedural_mesh.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/procedural_texture.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/gaits.cpp)
