# core/model/shape.cmake: the model's shape side (REFERENCE.md sections 2, 3, 6): base shape (SDF
# MLP + DMTet + Eikonal), instance deformation, articulation network, skeleton and posing, and
# their gradient-check cases.
list(APPEND PONY_MODEL_SOURCES
  sdf_exact.cpp
  base_shape.cpp
  deformation.cpp
  articulation.cpp
  posing.cpp
  leg_swap.cpp
  shape_model.cpp)
list(APPEND PONY_MODEL_CASE_SOURCES cases/shape_cases.cpp)
