# The `pony` CLI. Subcommands are thin: parse, call the library, report.
# gradcheck runs in double precision, so its command lives in a double-precision library.
if(PONY_GRADCHECK_CLI)
  add_library(pony_cli_gradcheck STATIC gradcheck_command.cpp)
  # PRIVATE: PONY_DOUBLE must stay inside this library, not reach the float code of pony itself.
  target_link_libraries(pony_cli_gradcheck PRIVATE pony_autodiff_cases pony_render_cases pony_render_geometry_cases
    pony_nn_cases pony_model_cases nlohmann_json::nlohmann_json)
  set(PONY_CLI_GRADCHECK_LIB pony_cli_gradcheck)
else()
  add_library(pony_cli_gradcheck STATIC gradcheck_unavailable.cpp)
  target_link_libraries(pony_cli_gradcheck PRIVATE pony_autodiff)
  set(PONY_CLI_GRADCHECK_LIB pony_cli_gradcheck)
endif()

add_executable(pony main.cpp cli.cpp info_command.cpp bench_command.cpp bench_mpi.cpp features_command.cpp synth_command.cpp
  prep_command.cpp train_command.cpp eval_command.cpp sample_command.cpp animate_command.cpp export_command.cpp
  ${PROJECT_SOURCE_DIR}/bench/registry.cpp ${PROJECT_SOURCE_DIR}/bench/peer.cpp
  ${PROJECT_SOURCE_DIR}/bench/bench_gemm.cpp ${PROJECT_SOURCE_DIR}/bench/bench_tape.cpp
  ${PROJECT_SOURCE_DIR}/bench/bench_mlp.cpp ${PROJECT_SOURCE_DIR}/bench/bench_layers_render.cpp
  ${PROJECT_SOURCE_DIR}/bench/bench_dmtet.cpp ${PROJECT_SOURCE_DIR}/bench/bench_vit.cpp
  ${PROJECT_SOURCE_DIR}/bench/bench_train_step.cpp ${PROJECT_SOURCE_DIR}/bench/bench_animate.cpp)
# PONY_SOURCE_DIR: where `pony bench` finds its peer scripts (bench/peers/).
target_compile_definitions(pony PRIVATE PONY_VERSION="${PROJECT_VERSION}" PONY_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
target_link_libraries(pony PRIVATE ${PONY_FLOAT_LIBS} Eigen3::Eigen ${PONY_CLI_GRADCHECK_LIB} OpenCL::OpenCL
  nlohmann_json::nlohmann_json)
if(PONY_NATIVE)
  target_compile_options(pony PRIVATE -march=native)
endif()
install(TARGETS pony RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
