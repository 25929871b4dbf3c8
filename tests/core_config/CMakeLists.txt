# tests/core_config: RunConfig JSON, presets and validation.
pony_add_gtest(test_core_config SOURCES config_test.cpp LIBS pony_config)
