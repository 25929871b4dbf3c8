# pony_add_library(<name> SOURCES ... [DEPS ...] [PUBLIC_LIBS ...] [HEADER_DIR dir])
# Creates pony_<name> (float) and pony_<name>_f64 (double, PONY_DOUBLE) from the same sources.
# DEPS are other pony libraries by short name (linked in the matching precision); PUBLIC_LIBS are
# external targets. Headers are installed under include/ponymation/<HEADER_DIR>/ (default <name>),
# and users include them as "<HEADER_DIR>/file.h", the same path as inside the tree.
set(PONY_FLOAT_LIBS "" CACHE INTERNAL "")
set(PONY_DOUBLE_LIBS "" CACHE INTERNAL "")

function(pony_add_library name)
  cmake_parse_arguments(ARG "" "HEADER_DIR" "SOURCES;DEPS;PUBLIC_LIBS;PRIVATE_LIBS" ${ARGN})
  if(NOT ARG_HEADER_DIR)
    set(ARG_HEADER_DIR ${name})
  endif()
  foreach(variant IN ITEMS float double)
    if(variant STREQUAL "float")
      set(target pony_${name})
      set(suffix "")
    else()
      set(target pony_${name}_f64)
      set(suffix "_f64")
    endif()
    add_library(${target} STATIC ${ARG_SOURCES})
    target_include_directories(${target} PUBLIC
      $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}>
      $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}/ponymation>)
    target_compile_features(${target} PUBLIC cxx_std_20)
    if(variant STREQUAL "double")
      target_compile_definitions(${target} PUBLIC PONY_DOUBLE)
    endif()
    if(PONY_NATIVE)
      # GCC vectorises with 256-bit registers on AVX-512 machines unless told otherwise; the
      # elementwise loops (activations, softmax, shading) run twice as wide with 512.
      target_compile_options(${target} PRIVATE -march=native -mprefer-vector-width=512)
    endif()
    target_compile_options(${target} PRIVATE -Wall -Wextra -Wno-unused-parameter)
    foreach(dep IN LISTS ARG_DEPS)
      target_link_libraries(${target} PUBLIC pony_${dep}${suffix})
    endforeach()
    target_link_libraries(${target} PUBLIC ${ARG_PUBLIC_LIBS} PRIVATE ${ARG_PRIVATE_LIBS})
    set_target_properties(${target} PROPERTIES EXPORT_NAME ${name}${suffix})
    install(TARGETS ${target} EXPORT ponymationTargets
      ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR} LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR})
    if(variant STREQUAL "float")
      set(PONY_FLOAT_LIBS "${PONY_FLOAT_LIBS};${target}" CACHE INTERNAL "")
    else()
      set(PONY_DOUBLE_LIBS "${PONY_DOUBLE_LIBS};${target}" CACHE INTERNAL "")
    endif()
  endforeach()
  file(GLOB headers RELATIVE ${CMAKE_CURRENT_SOURCE_DIR} ${CMAKE_CURRENT_SOURCE_DIR}/*.h)
  install(FILES ${headers} DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/ponymation/${ARG_HEADER_DIR})
endfunction()
