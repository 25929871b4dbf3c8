# tests/autodiff: tape semantics and kernels in the float build; the gradient-check harness itself
# in the double build (the precision `pony gradcheck` runs in).
pony_add_gtest(autodiff_tape SOURCES tape_test.cpp LIBS pony_autodiff)
pony_add_gtest(autodiff_ops_shape SOURCES ops_shape_test.cpp LIBS pony_autodiff)
pony_add_gtest(autodiff_broadcast SOURCES broadcast_test.cpp LIBS pony_autodiff)
pony_add_gtest(autodiff_thread_pool SOURCES thread_pool_test.cpp LIBS pony_autodiff)
pony_add_gtest(autodiff_gemm SOURCES gemm_test.cpp LIBS pony_autodiff)
pony_add_gtest(autodiff_profile SOURCES profile_test.cpp LIBS pony_autodiff)
# profile_test replaces operator new/delete to count allocations (see tape_test below).
target_compile_options(autodiff_profile PRIVATE -Wno-mismatched-new-delete)
pony_add_gtest(autodiff_gradcheck_harness SOURCES gradcheck_harness_test.cpp LIBS pony_autodiff_f64)
# tape_test replaces operator new/delete with malloc/free to count allocations; GCC mistakes the
# replaced pair for a mismatch.
target_compile_options(autodiff_tape PRIVATE -Wno-mismatched-new-delete)
pony_add_gtest(autodiff_dual SOURCES dual_test.cpp LIBS pony_autodiff_f64)
