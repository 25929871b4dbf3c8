# tests/nn_vit: the DINO ViT (nn/vit.h), its weight loader and `pony features`. The fixtures in
# tests/fixtures were made by tests/fixtures/make_vit_fixtures.py (PyTorch); no Python here.
# test_nn_vit needs only the library; test_nn_vit_cli runs the pony executable.
pony_add_gtest(test_nn_vit SOURCES vit_test.cpp LIBS pony_nn)
target_compile_definitions(test_nn_vit PRIVATE PONY_VIT_FIXTURES="${PROJECT_SOURCE_DIR}/tests/fixtures")

pony_add_gtest(test_nn_vit_cli SOURCES features_cli_test.cpp LIBS pony_nn pony_data opencv_imgcodecs)
target_compile_definitions(test_nn_vit_cli PRIVATE PONY_VIT_FIXTURES="${PROJECT_SOURCE_DIR}/tests/fixtures"
  PONY_EXE="$<TARGET_FILE:pony>")
add_dependencies(test_nn_vit_cli pony)
