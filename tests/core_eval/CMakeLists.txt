# tests/core_eval: the metrics of `pony eval` (core/eval) on hand-made cases and on a tiny
# procedural dataset (run_synth, 2 + 2 sequences x 4 frames, 64 px) with predictions rebuilt from
# its own ground truth, then perturbed.
pony_add_gtest(test_core_eval
  SOURCES test_eval_basic.cpp test_eval_dataset.cpp test_angle_stats.cpp
  LIBS pony_eval pony_synth nlohmann_json::nlohmann_json)
