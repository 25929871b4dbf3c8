# tests/render: unit tests of the render module (GoogleTest), the Embree agreement test, and the
# gradient-check driver of the render cases (also run by `pony gradcheck` once it links them).
find_package(embree 3 REQUIRED)

pony_add_gtest(test_render SOURCES test_raster.cpp test_embree.cpp LIBS pony_render embree)

add_executable(gradcheck_render gradcheck_render.cpp)
target_link_libraries(gradcheck_render PRIVATE pony_render_cases)
add_test(NAME render_gradcheck COMMAND gradcheck_render)
set_tests_properties(render_gradcheck PROPERTIES ENVIRONMENT "${PONY_TEST_ENV}" TIMEOUT 600)

# Stand-alone runner of the raster benchmark body (not a test).
add_executable(bench_raster bench_raster_main.cpp)
target_link_libraries(bench_raster PRIVATE pony_render)
