# tests/e2e_train: the assembled model trained end to end on a tiny procedural dataset (the tiny
# preset), through the same phase driver `pony train` uses.
pony_add_gtest(test_e2e_train SOURCES e2e_train_test.cpp LIBS pony_train pony_synth)
