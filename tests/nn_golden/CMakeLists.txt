# tests/nn_golden: the nn layers against PyTorch golden fixtures (tests/fixtures/*.safetensors,
# written by tests/fixtures/make_fixtures.py; the tests themselves never need Python).
pony_add_gtest(test_nn_golden SOURCES golden.cpp golden_layers_test.cpp golden_attention_test.cpp
  golden_optim_test.cpp LIBS pony_nn)
target_compile_definitions(test_nn_golden PRIVATE PONY_FIXTURE_DIR="${PROJECT_SOURCE_DIR}/tests/fixtures")
