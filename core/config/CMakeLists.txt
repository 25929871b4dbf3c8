# core/config: RunConfig (model, losses, schedule, training), its JSON form and the presets, which
# are embedded from presets/*.json at build time.
set(PONY_PRESET_HEADERS "")
foreach(p IN ITEMS paper cpu tiny)
  set(in ${CMAKE_CURRENT_SOURCE_DIR}/presets/${p}.json)
  set(out ${CMAKE_CURRENT_BINARY_DIR}/generated/core_presets/${p}_json.h)
  string(SUBSTRING ${p} 0 1 first)
  string(TOUPPER ${first} first)
  string(SUBSTRING ${p} 1 -1 rest)
  add_custom_command(OUTPUT ${out}
    COMMAND ${CMAKE_COMMAND} -DIN=${in} -DOUT=${out} -DNAME=kPreset${first}${rest} -P ${PROJECT_SOURCE_DIR}/render/cmake/embed_cl.cmake
    DEPENDS ${in} ${PROJECT_SOURCE_DIR}/render/cmake/embed_cl.cmake
    COMMENT "Embedding preset ${p}.json")
  list(APPEND PONY_PRESET_HEADERS ${out})
endforeach()
pony_core_add_library(config
  SOURCES run_config.cpp ${PONY_PRESET_HEADERS}
  PUBLIC_LIBS nlohmann_json::nlohmann_json)
target_include_directories(pony_config PRIVATE ${CMAKE_CURRENT_BINARY_DIR}/generated)
