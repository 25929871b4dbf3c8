# tests/: GoogleTest unit tests (one folder per module) and end-to-end checks of the CLI and the
# installed package, all run by CTest. PoCL's kernel cache is kept inside the build tree.
find_package(GTest REQUIRED)
include(GoogleTest)

set(PONY_TEST_ENV "POCL_CACHE_DIR=${CMAKE_BINARY_DIR}/pocl-cache")

# pony_add_gtest(<name> SOURCES ... LIBS ...): a GoogleTest executable whose tests CTest lists as
# <name>.<Suite>.<Test>. Discovery runs at test time, so building does not run the binaries.
function(pony_add_gtest name)
  cmake_parse_arguments(ARG "" "" "SOURCES;LIBS" ${ARGN})
  add_executable(${name} ${ARG_SOURCES})
  target_link_libraries(${name} PRIVATE ${ARG_LIBS} GTest::gtest_main)
  target_compile_options(${name} PRIVATE -Wall -Wextra -Wno-unused-parameter)
  if(PONY_NATIVE)
    target_compile_options(${name} PRIVATE -march=native)
  endif()
  gtest_discover_tests(${name} TEST_PREFIX "${name}." DISCOVERY_MODE PRE_TEST DISCOVERY_TIMEOUT 30
    PROPERTIES ENVIRONMENT "${PONY_TEST_ENV}" TIMEOUT 120)
endfunction()

# One folder per module (or part of one); every folder with a CMakeLists.txt joins the run, in
# alphabetical order. CONFIGURE_DEPENDS re-globs on each build, so a new folder needs no edit here.
file(GLOB pony_test_dirs CONFIGURE_DEPENDS RELATIVE ${CMAKE_CURRENT_SOURCE_DIR}
  ${CMAKE_CURRENT_SOURCE_DIR}/*/CMakeLists.txt)
list(SORT pony_test_dirs)
foreach(cmakelists IN LISTS pony_test_dirs)
  get_filename_component(dir ${cmakelists} DIRECTORY)
  add_subdirectory(${dir})
endforeach()

# Every registered gradient-check case must pass (the tests of the f64 libraries check them too).
if(PONY_GRADCHECK_CLI)
  add_test(NAME gradcheck COMMAND $<TARGET_FILE:pony> gradcheck)
  set_tests_properties(gradcheck PROPERTIES ENVIRONMENT "${PONY_TEST_ENV}" TIMEOUT 600)
endif()
# Every subcommand answers --help; unknown commands and options are bad input (exit 2).
add_test(NAME cli_help COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli_help.sh $<TARGET_FILE:pony>)
# Installs the build to a scratch prefix and builds apps/simulator_example against it.
add_test(NAME install_and_embed
  COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/install_and_embed.sh ${CMAKE_BINARY_DIR}
          ${PROJECT_SOURCE_DIR}/apps/simulator_example ${CMAKE_CURRENT_BINARY_DIR}/install_and_embed
          ${CMAKE_CXX_COMPILER})
set_tests_properties(cli_help install_and_embed PROPERTIES ENVIRONMENT "${PONY_TEST_ENV}")
set_tests_properties(cli_help PROPERTIES TIMEOUT 60)
set_tests_properties(install_and_embed PROPERTIES TIMEOUT 600)
