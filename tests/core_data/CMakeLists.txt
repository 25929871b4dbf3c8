# tests/core_data: the training-data loader of core/data (scan and validation, frame tensors,
# clips, prefetch). Each test writes a tiny dataset into a temporary directory.
pony_add_gtest(test_core_data
  SOURCES test_scan.cpp test_frame_tensors.cpp test_clip_loader.cpp test_scan_speed.cpp
  LIBS pony_data)
