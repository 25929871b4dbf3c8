include(${CMAKE_CURRENT_SOURCE_DIR}/layers.cmake)
pony_add_library(nn
  SOURCES params.cpp optim.cpp safetensors.cpp checkpoint.cpp ${PONY_NN_LAYER_SOURCES}
  DEPS autodiff
  PUBLIC_LIBS nlohmann_json::nlohmann_json)
include(${CMAKE_CURRENT_SOURCE_DIR}/layers_cases.cmake)
# Lets the optimizer's sqrt vectorise; results are unchanged (sqrt stays correctly rounded).
set_source_files_properties(optim.cpp PROPERTIES COMPILE_OPTIONS -fno-math-errno)
