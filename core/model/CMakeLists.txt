# core/model: the Ponymation reconstruction model's parts as tape ops, built in both precisions
# like autodiff/nn/render so that `pony gradcheck` checks them in double. Each part's .cmake file
# appends its sources to PONY_MODEL_SOURCES and its gradient-check cases to PONY_MODEL_CASE_SOURCES:
#   viewpoint (here), shape.cmake (base shape, deformation, skeleton, articulation, posing),
#   image.cmake (encoder, texture/feature/light fields, rendering), losses.cmake (section 9),
#   vae.cmake (the stage-2 motion VAE and chained long sequences).
set(PONY_MODEL_SOURCES viewpoint.cpp)
set(PONY_MODEL_CASE_SOURCES cases/model_cases.cpp)
include(${CMAKE_CURRENT_SOURCE_DIR}/shape.cmake OPTIONAL)
include(${CMAKE_CURRENT_SOURCE_DIR}/image.cmake OPTIONAL)
include(${CMAKE_CURRENT_SOURCE_DIR}/losses.cmake OPTIONAL)
include(${CMAKE_CURRENT_SOURCE_DIR}/vae.cmake OPTIONAL)

pony_add_library(model
  SOURCES ${PONY_MODEL_SOURCES}
  DEPS autodiff nn render
  HEADER_DIR core/model)

# Gradient-check cases of the model parts: double precision only.
add_library(pony_model_cases STATIC ${PONY_MODEL_CASE_SOURCES})
target_link_libraries(pony_model_cases PUBLIC pony_model_f64 pony_autodiff_cases pony_nn_cases)
if(PONY_NATIVE)
  target_compile_options(pony_model_cases PRIVATE -march=native)
endif()
