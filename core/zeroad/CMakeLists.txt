# core/zeroad: readers for 0 A.D. art (PMD meshes, PSA clips, DDS textures, skeleton and actor
# XML) and the 0 A.D. animals as AnimalRigs, read from the cache scripts/fetch-0ad fills.
find_package(tinyxml2 REQUIRED)
pony_core_add_library(zeroad
  SOURCES byte_reader.cpp pmd.cpp psa.cpp dds.cpp skeleton_xml.cpp actor_xml.cpp zeroad_keypoints.cpp
          zeroad_animal.cpp
  DEPS pony_data
  PRIVATE_LIBS tinyxml2::tinyxml2)
