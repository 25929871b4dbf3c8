# tests/e2e_train: the assembled model trained end to end on a tiny procedural dataset (the tiny
# preset), through the same phase driver `pony train` uses.
pony_add_gtest(test_e2e_train SOURCES e2e_train_test.cpp predict_split_test.cpp LIBS pony_train pony_synth)
add_test(NAME e2e_cli_train_eval COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli_train_eval.sh $<TARGET_FILE:pony>)
set_tests_properties(e2e_cli_train_eval PROPERTIES ENVIRONMENT "${PONY_TEST_ENV}" TIMEOUT 300)
