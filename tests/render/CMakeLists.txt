# tests/render: unit tests of the render module (GoogleTest) and the Embree agreement test.
# The render gradient-check cases run in the `gradcheck` test (pony gradcheck links them).
find_package(embree 3 REQUIRED)

pony_add_gtest(test_render SOURCES test_raster.cpp test_embree.cpp test_silhouette_simd.cpp LIBS pony_render embree)

# Stand-alone runner of the raster benchmark body (not a test).
add_executable(bench_raster bench_raster_main.cpp)
target_link_libraries(bench_raster PRIVATE pony_render)

# Stand-alone timing of soft_silhouette per backend (not a test).
add_executable(bench_silhouette bench_silhouette_main.cpp)
target_link_libraries(bench_silhouette PRIVATE pony_render)
