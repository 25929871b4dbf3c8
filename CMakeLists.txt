# Ponymation in C++: top-level build. One library target per folder, each built twice from the
# same sources: pony_<name> (float) and pony_<name>_f64 (double, for gradient checks).
cmake_minimum_required(VERSION 3.25)
project(ponymation VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(PONY_NATIVE "Compile for this machine's CPU (-march=native)" ON)
option(PONY_BUILD_TESTS "Build the tests" ON)
# OFF leaves `pony gradcheck` (and the double-precision build of the whole tree it needs) out of
# `pony`, e.g. for the sanitizer pass of scripts/test; the command then says how to get it.
option(PONY_GRADCHECK_CLI "Build pony gradcheck (links the double-precision libraries)" ON)
# Sanitizers for every target, e.g. -DPONY_SANITIZE=address,undefined (tests/fuzz/README.md).
set(PONY_SANITIZE "" CACHE STRING "Comma-separated -fsanitize= list applied to every target (empty: none)")
if(PONY_SANITIZE)
  add_compile_options(-fsanitize=${PONY_SANITIZE} -fno-omit-frame-pointer -fno-sanitize-recover=all)
  add_link_options(-fsanitize=${PONY_SANITIZE})
endif()

include(GNUInstallDirs)
include(cmake/PonyLibrary.cmake)

find_package(Threads REQUIRED)
find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(OpenCL REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
# MPI data-parallel training (core/train/communicator_mpi.cpp): AUTO turns it on when MPI's C
# bindings are found, ON requires them, OFF builds the single-process communicator only. The
# project is C++ only, so they are looked up as FindMPI's CXX component without the (deprecated)
# MPI C++ bindings: the C API through the C++ compiler, which embedding projects can find too.
set(PONY_MPI AUTO CACHE STRING "MPI data-parallel training: AUTO, ON or OFF")
set_property(CACHE PONY_MPI PROPERTY STRINGS AUTO ON OFF)
set(PONY_HAVE_MPI OFF)
if(NOT PONY_MPI STREQUAL "OFF")
  set(MPI_CXX_SKIP_MPICXX ON)
  if(PONY_MPI STREQUAL "ON")
    find_package(MPI REQUIRED COMPONENTS CXX)
  else()
    find_package(MPI QUIET COMPONENTS CXX)
  endif()
  if(MPI_CXX_FOUND)
    set(PONY_HAVE_MPI ON)
  endif()
endif()
message(STATUS "ponymation: MPI data-parallel training ${PONY_HAVE_MPI} (PONY_MPI=${PONY_MPI})")

add_subdirectory(autodiff)
add_subdirectory(nn)
add_subdirectory(render)
add_subdirectory(core)
add_subdirectory(apps)

# ponymation::ponymation: everything a C++ program embedding the library links.
add_library(ponymation INTERFACE)
target_link_libraries(ponymation INTERFACE ${PONY_FLOAT_LIBS})
add_library(ponymation_f64 INTERFACE)
target_link_libraries(ponymation_f64 INTERFACE ${PONY_DOUBLE_LIBS})
add_library(ponymation::ponymation ALIAS ponymation)
add_library(ponymation::ponymation_f64 ALIAS ponymation_f64)
install(TARGETS ponymation ponymation_f64 EXPORT ponymationTargets)

include(CMakePackageConfigHelpers)
install(EXPORT ponymationTargets NAMESPACE ponymation:: DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/ponymation)
configure_package_config_file(cmake/ponymationConfig.cmake.in ${CMAKE_CURRENT_BINARY_DIR}/ponymationConfig.cmake
  INSTALL_DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/ponymation)
write_basic_package_version_file(${CMAKE_CURRENT_BINARY_DIR}/ponymationConfigVersion.cmake
  COMPATIBILITY SameMinorVersion)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/ponymationConfig.cmake ${CMAKE_CURRENT_BINARY_DIR}/ponymationConfigVersion.cmake
  DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/ponymation)

if(PONY_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
