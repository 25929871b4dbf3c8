# tests/core_train: the section-9 losses on hand-made tensors (float build) and the trainer
# infrastructure (run directory, checkpoints and resume, plots, vis, the phase driver) on a toy
# model trained on a tiny dataset written by each test.
pony_add_gtest(test_core_train
  SOURCES losses_test.cpp run_dir_test.cpp phase_driver_test.cpp
  LIBS pony_train)
