# tests/core_prep: pony prep on a small video the test renders itself (two textured blobs that
# cross, one of which stands still for a while), plus the parts (smoother, masks, crops).
pony_add_gtest(test_core_prep SOURCES scene.cpp test_prep.cpp test_parts.cpp LIBS pony_prep)
