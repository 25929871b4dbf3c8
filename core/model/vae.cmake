# vae.cmake: the stage-2 motion VAE (REFERENCE.md section 7), its loss and window chaining
# (motion_vae.h), and its gradient-check cases.
list(APPEND PONY_MODEL_SOURCES motion_vae.cpp)
list(APPEND PONY_MODEL_CASE_SOURCES cases/vae_cases.cpp)
