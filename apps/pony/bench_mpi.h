// bench_mpi.h: the MPI figures of `pony bench` (mpi_allreduce, mpi_step_overhead). They live in
// the app, not in bench/, because they need more than one process: outside mpirun, mpi_allreduce
// re-launches this binary as `mpirun -np 2 pony bench --json mpi_allreduce` and reads the JSON
// line rank 0 prints (run under mpirun it measures directly, on the ranks it was given);
// mpi_step_overhead times `pony train --preset tiny` with 1 thread per rank, once alone and once
// as 2 ranks (weak scaling).
#pragma once
#include <string>

#include "bench/bench.h"
#include "core/train/communicator.h"

namespace pony::cli {

struct MpiBench {
  const char* name;
  const char* what;
};
inline constexpr MpiBench kMpiBenches[] = {
    {"mpi_allreduce", "all-reduce of the cpu preset's gradient buffer, 2 ranks (runs mpirun)"},
    {"mpi_step_overhead", "tiny step time, 2 ranks x 1 thread vs 1 (weak scaling; runs mpirun)"},
};

bool is_mpi_bench(const std::string& name);
// Why an MPI figure cannot be measured here, or "".
std::string mpi_unavailable();
// mpi_allreduce on the ranks of `comm` (this process is one of mpirun's ranks).
bench::Result measure_allreduce(const bench::Context& ctx, train::Communicator& comm);
// mpi_allreduce from one process: re-launches this binary under mpirun -np 2.
bench::Result run_allreduce(const bench::Context& ctx);
bench::Result run_step_overhead(const bench::Context& ctx);

}  // namespace pony::cli
