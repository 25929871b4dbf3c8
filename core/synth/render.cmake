# core/synth/render.cmake: the synthetic video renderer and the `pony synth` driver (included by
# core/synth/CMakeLists.txt).
list(APPEND PONY_SYNTH_SOURCES
  ${CMAKE_CURRENT_SOURCE_DIR}/scene.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/pinhole.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/camera_path.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/crop_tracker.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/background.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/raycast.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/keypoint_visibility.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/frame_renderer.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/dataset_writer.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/clip_speed.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/asset_source.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/synth.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/contact_sheet.cpp)
