# tests/core_zeroad: the 0 A.D. readers on synthetic byte streams (exact decodes, truncation and
# corruption errors) and, when scripts/fetch-0ad has filled the cache, on the real horse.
pony_add_gtest(test_core_zeroad
  SOURCES test_binary_readers.cpp test_dds.cpp test_xml_readers.cpp test_horse.cpp
  LIBS pony_zeroad)
