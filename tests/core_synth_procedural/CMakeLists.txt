# tests/core_synth_procedural: the procedural quadrupeds (determinism, rig validity, canonical
# frame, keypoints, closed outward mesh) and their gaits (loops, footfall order, flight, ground
# contact, skinning coherence).
pony_add_gtest(test_core_synth_procedural SOURCES test_procedural_animal.cpp test_gaits.cpp LIBS pony_synth)
