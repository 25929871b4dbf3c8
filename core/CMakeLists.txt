# core: Ponymation itself. config/ (RunConfig and presets), data/ (dataset format, animal rigs,
# loader), features/ (ViT features and PCA feat16), zeroad/ (0 A.D. asset readers), synth/
# (procedural animals, the synthetic video renderer), prep/ (real-video preprocessing), model/
# (the model parts as tape ops, both precisions), train/ (run directory, checkpoints, plots, the
# phase driver), eval/ (the metrics of `pony eval`), infer/ (`pony sample` and `pony animate`).
# Data code does not differentiate anything, so these libraries are built once, in float, and
# link the float render library (pony_core_add_library). Headers install under
# include/ponymation/core/<name>/ and are included as "core/<name>/file.h".
find_package(OpenCV REQUIRED COMPONENTS core imgproc imgcodecs videoio video)
find_package(embree 3 REQUIRED)

function(pony_core_add_library name)
  cmake_parse_arguments(ARG "" "" "SOURCES;DEPS;PUBLIC_LIBS;PRIVATE_LIBS" ${ARGN})
  set(target pony_${name})
  add_library(${target} STATIC ${ARG_SOURCES})
  target_include_directories(${target} PUBLIC
    $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}>
    $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}/ponymation>)
  target_compile_features(${target} PUBLIC cxx_std_20)
  if(PONY_NATIVE)
    target_compile_options(${target} PRIVATE -march=native)
  endif()
  target_compile_options(${target} PRIVATE -Wall -Wextra -Wno-unused-parameter)
  target_link_libraries(${target} PUBLIC ${ARG_DEPS} ${ARG_PUBLIC_LIBS} PRIVATE ${ARG_PRIVATE_LIBS})
  set_target_properties(${target} PROPERTIES EXPORT_NAME ${name})
  install(TARGETS ${target} EXPORT ponymationTargets
    ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR} LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR})
  set(PONY_FLOAT_LIBS "${PONY_FLOAT_LIBS};${target}" CACHE INTERNAL "")
  file(GLOB headers RELATIVE ${CMAKE_CURRENT_SOURCE_DIR} ${CMAKE_CURRENT_SOURCE_DIR}/*.h)
  install(FILES ${headers} DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/ponymation/core/${name})
endfunction()

add_subdirectory(config)
add_subdirectory(data)
add_subdirectory(features)
add_subdirectory(zeroad)
add_subdirectory(synth)
add_subdirectory(prep)
add_subdirectory(model)
add_subdirectory(train)
add_subdirectory(eval)
add_subdirectory(infer)
