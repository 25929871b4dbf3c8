# core/synth: procedural quadrupeds and their gaits (procedural.cmake) and the synthetic video
# renderer behind `pony synth` (render.cmake). Each half appends its sources to PONY_SYNTH_SOURCES.
set(PONY_SYNTH_SOURCES "")
include(${CMAKE_CURRENT_SOURCE_DIR}/procedural.cmake)
include(${CMAKE_CURRENT_SOURCE_DIR}/render.cmake OPTIONAL)
pony_core_add_library(synth SOURCES ${PONY_SYNTH_SOURCES} DEPS pony_data pony_zeroad pony_render
  PUBLIC_LIBS embree opencv_core opencv_imgproc Eigen3::Eigen)
