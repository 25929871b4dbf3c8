# render: camera, soft rasterizer (OpenCL kernels with C++ references), interpolation, soft
# silhouette, deferred-shading helpers, and the raster benchmark body.

# Embed each kernel as a C++ raw string header under the build dir (render_kernels/<name>_cl.h).
set(PONY_RENDER_KERNELS common raster silhouette)
set(PONY_RENDER_KERNEL_HEADERS "")
foreach(k IN LISTS PONY_RENDER_KERNELS)
  set(in ${CMAKE_CURRENT_SOURCE_DIR}/kernels/${k}.cl)
  set(out ${CMAKE_CURRENT_BINARY_DIR}/generated/render_kernels/${k}_cl.h)
  add_custom_command(OUTPUT ${out}
    COMMAND ${CMAKE_COMMAND} -DIN=${in} -DOUT=${out} -DNAME=k${k}_cl -P ${CMAKE_CURRENT_SOURCE_DIR}/cmake/embed_cl.cmake
    DEPENDS ${in} ${CMAKE_CURRENT_SOURCE_DIR}/cmake/embed_cl.cmake
    COMMENT "Embedding OpenCL kernel ${k}.cl")
  list(APPEND PONY_RENDER_KERNEL_HEADERS ${out})
endforeach()

include(${CMAKE_CURRENT_SOURCE_DIR}/geometry.cmake)
pony_add_library(render
  SOURCES camera.cpp raster_backend.cpp opencl_runtime.cpp raster_setup.cpp raster_cpu.cpp rasterize.cpp
          interpolate.cpp silhouette.cpp silhouette_simd.cpp shading.cpp test_meshes.cpp bench_raster.cpp antialias.cpp downsample.cpp ${PONY_RENDER_KERNEL_HEADERS}
          ${PONY_GEOMETRY_SOURCES}
  DEPS autodiff
  PUBLIC_LIBS OpenCL::OpenCL)
foreach(t IN ITEMS pony_render pony_render_f64)
  target_include_directories(${t} PRIVATE ${CMAKE_CURRENT_BINARY_DIR}/generated)
endforeach()
# The C++ references must round like the OpenCL kernels (FP_CONTRACT OFF there).
set_source_files_properties(raster_setup.cpp raster_cpu.cpp PROPERTIES COMPILE_OPTIONS -ffp-contract=off)

# Gradient-check cases of the render ops: double precision only.
add_library(pony_render_cases STATIC cases/render_cases.cpp cases/antialias_cases.cpp)
target_link_libraries(pony_render_cases PUBLIC pony_render_f64 pony_autodiff_cases)
if(PONY_NATIVE)
  target_compile_options(pony_render_cases PRIVATE -march=native)
endif()

# The geometry half's gradient-check cases (needs pony_render_f64, defined above).
include(${CMAKE_CURRENT_SOURCE_DIR}/geometry_cases.cmake)
