# tests/core_model_image: the model's image side: encoder shapes and kinds, the light layout, the
# renderer's coverage, compositing and canonical feature lookup, visualisations, parameter counts.
pony_add_gtest(test_core_model_image SOURCES image_test.cpp LIBS pony_model pony_config)
