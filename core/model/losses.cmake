# losses.cmake: the section-9 objective (losses.h) and its gradient-check cases.
list(APPEND PONY_MODEL_SOURCES losses.cpp)
list(APPEND PONY_MODEL_CASE_SOURCES cases/loss_cases.cpp)
