# tests/faults: training survives faults (issue 9): kill -9 at random moments then --resume ends
# bit-identical to an uninterrupted run, a damaged newest checkpoint falls back to the previous
# one, a full disk during a checkpoint write keeps the previous checkpoints and names the file,
# and a 1,000-step run holds its resident memory flat.
pony_add_gtest(faults_kill_resume SOURCES kill_resume_test.cpp LIBS pony_train nlohmann_json::nlohmann_json)
target_compile_definitions(faults_kill_resume PRIVATE PONY_EXE="$<TARGET_FILE:pony>")
add_dependencies(faults_kill_resume pony)
pony_add_gtest(faults_disk_full SOURCES disk_full_test.cpp LIBS pony_train pony_data)
pony_add_gtest(faults_memory SOURCES memory_test.cpp LIBS pony_train pony_synth)
# These take ~30 s on two idle cores but several minutes on a loaded machine (each kill trial
# waits for real training steps): a longer timeout than pony_add_gtest's, set after discovery.
file(WRITE ${CMAKE_CURRENT_BINARY_DIR}/faults_timeouts.cmake
  "set_tests_properties(faults_kill_resume.KillResume.TenKillNineTrialsResumeToTheUninterruptedParametersBitForBit
     faults_memory.Memory.AThousandStepTinyRunHoldsItsResidentSetFlatAfterWarmUp PROPERTIES TIMEOUT 600)\n")
set_property(DIRECTORY APPEND PROPERTY TEST_INCLUDE_FILES ${CMAKE_CURRENT_BINARY_DIR}/faults_timeouts.cmake)
