# tests/mpi: `pony train` under mpirun (2 ranks): --deterministic gives the bits of one process
# with the same global batch, the plain all-reduce agrees within 1e-6 relative, rank 0 alone
# writes the run directory, and a run resumed under mpirun equals an uninterrupted one. The
# tests skip (with the reason) when the build has no MPI or mpirun is missing.
find_program(PONY_MPIRUN NAMES mpirun mpiexec HINTS ${MPIEXEC_EXECUTABLE})
if(NOT PONY_MPIRUN)
  set(PONY_MPIRUN "")
endif()
pony_add_gtest(test_mpi SOURCES mpi_train_test.cpp LIBS pony_nn)
if(PONY_HAVE_MPI)
  set(pony_mpi_built 1)
else()
  set(pony_mpi_built 0)
endif()
target_compile_definitions(test_mpi PRIVATE PONY_BIN="$<TARGET_FILE:pony>" PONY_MPIRUN="${PONY_MPIRUN}"
  PONY_MPI_BUILT=${pony_mpi_built})
add_dependencies(test_mpi pony)
