# tests/core_train_stage2: stage 2 (the motion VAE on cached stage-1 predictions, and with the
# paper's rendering losses) on the tiny preset and a tiny procedural dataset, through the phase
# driver `pony train` uses; and load_checkpoint's allow_missing_prefixes, which lets stage 2 start
# from a stage-1 checkpoint.
pony_add_gtest(test_core_train_stage2 SOURCES stage2_test.cpp LIBS pony_train pony_synth)
