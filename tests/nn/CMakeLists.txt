# tests/nn: unit tests of the nn training utilities (float and double builds) and the safetensors
# fuzz driver. pony_add_gtest comes from tests/CMakeLists.txt.
set(PONY_NN_TRAIN_TESTS params_test.cpp optim_test.cpp safetensors_test.cpp checkpoint_test.cpp)
pony_add_gtest(nn SOURCES ${PONY_NN_TRAIN_TESTS} LIBS pony_nn)
pony_add_gtest(nn_f64 SOURCES ${PONY_NN_TRAIN_TESTS} LIBS pony_nn_f64)

# Plain build: a deterministic mutation loop over 20000 inputs (under a second). See the file's
# header for the libFuzzer build.
add_executable(nn_fuzz_safetensors fuzz_safetensors.cpp)
target_link_libraries(nn_fuzz_safetensors PRIVATE pony_nn)
target_compile_options(nn_fuzz_safetensors PRIVATE -Wall -Wextra -Wno-unused-parameter)
add_test(NAME nn.fuzz_safetensors COMMAND nn_fuzz_safetensors 20000)
set_tests_properties(nn.fuzz_safetensors PROPERTIES TIMEOUT 120)
