# tests/fuzz: one fuzz target per parser (fuzz_<parser>.cpp). Each file builds plain into a
# deterministic mutation driver that CTest runs for a bounded number of inputs (the whole folder
# in a few seconds), or with clang and -DPONY_LIBFUZZER into a libFuzzer target
# (run_libfuzzer.sh; not part of the default run). corpus/<parser>/ holds the committed seeds
# (`fuzz_<parser> --write-corpus corpus/<parser>` regenerates them); CTest also replays them.

# With -DPONY_LIBFUZZER=ON (clang only; run_libfuzzer.sh sets it) the same files build into
# libFuzzer binaries instead, and no CTest test is registered.
option(PONY_LIBFUZZER "Build tests/fuzz as libFuzzer targets (clang; see run_libfuzzer.sh)" OFF)

# pony_add_fuzz(<parser> ITERATIONS n LIBS ...): target fuzz_<parser>, tests fuzz.<parser> (mutation
# run) and fuzz.<parser>.corpus (replays corpus/<parser>/*).
function(pony_add_fuzz parser)
  cmake_parse_arguments(ARG "" "ITERATIONS" "LIBS" ${ARGN})
  set(exe fuzz_${parser})
  add_executable(${exe} ${exe}.cpp)
  target_link_libraries(${exe} PRIVATE ${ARG_LIBS})
  if(PONY_LIBFUZZER)
    target_compile_definitions(${exe} PRIVATE PONY_LIBFUZZER)
    target_compile_options(${exe} PRIVATE -fsanitize=fuzzer)
    target_link_options(${exe} PRIVATE -fsanitize=fuzzer)
    return()
  endif()
  # The allocation cap replaces operator new, which a sanitizer runtime owns.
  if(NOT PONY_SANITIZE)
    target_sources(${exe} PRIVATE fuzz_alloc_guard.cpp)
  endif()
  target_compile_options(${exe} PRIVATE -Wall -Wextra -Wno-unused-parameter)
  set(work ${CMAKE_CURRENT_BINARY_DIR}/work_${parser})
  file(MAKE_DIRECTORY ${work})
  add_test(NAME fuzz.${parser} COMMAND ${exe} ${ARG_ITERATIONS} WORKING_DIRECTORY ${work})
  file(GLOB seeds CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/corpus/${parser}/*)
  if(seeds)
    add_test(NAME fuzz.${parser}.corpus COMMAND ${exe} --replay ${seeds} WORKING_DIRECTORY ${work})
  endif()
  set_tests_properties(fuzz.${parser} PROPERTIES TIMEOUT 60)
endfunction()

pony_add_fuzz(pmd ITERATIONS 100000 LIBS pony_zeroad)
pony_add_fuzz(psa ITERATIONS 100000 LIBS pony_zeroad)
pony_add_fuzz(dds ITERATIONS 50000 LIBS pony_zeroad)
pony_add_fuzz(skeleton_xml ITERATIONS 50000 LIBS pony_zeroad)
pony_add_fuzz(actor_xml ITERATIONS 50000 LIBS pony_zeroad)
pony_add_fuzz(box ITERATIONS 50000 LIBS pony_data)
pony_add_fuzz(ground_truth ITERATIONS 30000 LIBS pony_data)
pony_add_fuzz(run_config ITERATIONS 20000 LIBS pony_config)
pony_add_fuzz(checkpoint ITERATIONS 20000 LIBS pony_nn)
pony_add_fuzz(image_header ITERATIONS 30000 LIBS pony_data)
pony_add_fuzz(checkpoint_sidecar ITERATIONS 5000 LIBS pony_train)
