# tests/core_model: behaviour of the model parts (their gradients are checked by `pony gradcheck`).
pony_add_gtest(test_core_model SOURCES viewpoint_test.cpp LIBS pony_model)
