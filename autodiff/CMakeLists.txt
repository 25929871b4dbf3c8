pony_add_library(autodiff
  SOURCES arena.cpp tensor.cpp tape.cpp thread_pool.cpp gemm.cpp broadcast.cpp gradcheck.cpp
          ops_elementwise.cpp ops_reduce.cpp ops_loss.cpp ops_linalg.cpp ops_shape.cpp ops_nn.cpp
          ops_geometry.cpp dual.cpp
  PUBLIC_LIBS Threads::Threads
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
