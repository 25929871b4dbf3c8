# The scalar-independent pieces (arena, thread pool, broadcasting plans) are compiled once and
# shared by both precisions, so the float and double libraries never define the same symbol.
add_library(pony_base STATIC arena.cpp thread_pool.cpp broadcast.cpp)
target_include_directories(pony_base PUBLIC
  $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}> $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}/ponymation>)
target_compile_features(pony_base PUBLIC cxx_std_20)
target_link_libraries(pony_base PUBLIC Threads::Threads)
if(PONY_NATIVE)
  target_compile_options(pony_base PRIVATE -march=native)
endif()
set_target_properties(pony_base PROPERTIES EXPORT_NAME base)
install(TARGETS pony_base EXPORT ponymationTargets ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR})

pony_add_library(autodiff
  SOURCES tensor.cpp tape.cpp gemm.cpp gradcheck.cpp
          ops_elementwise.cpp ops_reduce.cpp ops_loss.cpp ops_linalg.cpp ops_shape.cpp ops_nn.cpp
          ops_geometry.cpp dual.cpp
  PUBLIC_LIBS pony_base
  PRIVATE_LIBS Eigen3::Eigen)

# Gradient-check cases of the autodiff ops: double precision only.
add_library(pony_autodiff_cases STATIC
  cases/case_helpers.cpp cases/all_cases.cpp cases/elementwise_cases.cpp cases/reduce_cases.cpp
  cases/loss_cases.cpp cases/linalg_cases.cpp cases/shape_cases.cpp cases/nnops_cases.cpp
  cases/geometry_cases.cpp cases/dual_cases.cpp)
target_link_libraries(pony_autodiff_cases PUBLIC pony_autodiff_f64)
if(PONY_NATIVE)
  target_compile_options(pony_autodiff_cases PRIVATE -march=native)
endif()
