# image.cmake: the model's image side (REFERENCE.md sections 3, 4, 8): the encoder (conv or DINO
# token heads), the texture / feature / light fields and the deferred renderer.
list(APPEND PONY_MODEL_SOURCES encoder.cpp appearance.cpp renderer.cpp)
list(APPEND PONY_MODEL_CASE_SOURCES cases/image_cases.cpp)
