add_subdirectory(pony)
