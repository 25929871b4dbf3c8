# tests/step_profile: the step profiler (autodiff/profile.h) on the assembled model's training
# step (core/train/step_bench.h), tiny preset, synthetic frames made in memory.
pony_add_gtest(test_step_profile SOURCES step_profile_test.cpp LIBS pony_train)
