# tests/core_synth: the synthetic video renderer and `pony synth` (core/synth): a tiny procedural
# dataset written to a temporary directory and checked against independent Embree ray casts, the
# oracle and the projection of DATA.md; determinism; option errors; crops, cameras, progress.
pony_add_gtest(test_core_synth
  SOURCES test_synth_dataset.cpp test_synth_parts.cpp test_synth_motion.cpp
  LIBS pony_synth)
