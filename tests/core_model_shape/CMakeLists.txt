# tests/core_model_shape: behaviour of the model's shape side (base shape, deformation,
# articulation, posing); their gradients are checked by `pony gradcheck` (cases/shape_cases.cpp).
pony_add_gtest(test_core_model_shape SOURCES shape_test.cpp leg_swap_test.cpp LIBS pony_model pony_config)
