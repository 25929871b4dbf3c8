# core/model: the Ponymation reconstruction model's parts as tape ops (viewpoint hypotheses, ...).
# Built in both precisions like autodiff/nn/render, so that `pony gradcheck` checks them in double.
pony_add_library(model
  SOURCES viewpoint.cpp
  DEPS autodiff nn render
  HEADER_DIR core/model)

# Gradient-check cases of the model parts: double precision only.
add_library(pony_model_cases STATIC cases/model_cases.cpp)
target_link_libraries(pony_model_cases PUBLIC pony_model_f64 pony_autodiff_cases)
if(PONY_NATIVE)
  target_compile_options(pony_model_cases PRIVATE -march=native)
endif()
