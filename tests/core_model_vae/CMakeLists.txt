# tests/core_model_vae: behaviour of the stage-2 motion VAE (core/model/motion_vae.h); its
# gradients are checked by `pony gradcheck` (core/model/cases/vae_cases.cpp).
pony_add_gtest(test_core_model_vae SOURCES vae_test.cpp LIBS pony_model pony_config)
