// communicator.h: the collective operations data-parallel training needs (size, rank, sums,
// gathers, broadcasts, barrier), behind an interface so that MPI stays out of the library's
// public headers and a build without MPI still trains in one process.
//
// Buffers are spans of float or double, summed element-wise across ranks in place. Every rank
// must make the same calls in the same order with the same lengths (the usual MPI contract);
// allgather concatenates each rank's equal-length span in rank order.
//
// make_communicator() gives the MPI implementation when the library was built with MPI
// (PONY_MPI) and the process was started by an MPI launcher (mpirun sets OMPI_COMM_WORLD_SIZE,
// PMI_SIZE or PMIX_RANK); otherwise the single-process one, so a plain `pony train` never starts
// MPI. The MPI one initialises MPI when made and finalises it when destroyed; at most one may exist.
#pragma once
#include <cstddef>
#include <memory>
#include <span>
#include <string>

namespace pony::train {

class Communicator {
 public:
  virtual ~Communicator();
  virtual int size() const = 0;
  virtual int rank() const = 0;
  bool root() const { return rank() == 0; }
  virtual std::string kind() const = 0;  // "local" or "mpi"

  virtual void allreduce_sum(std::span<float> data) = 0;
  virtual void allreduce_sum(std::span<double> data) = 0;
  // all.size() must be size() * mine.size(); rank r's values land at [r * mine.size(), ...).
  virtual void allgather(std::span<const float> mine, std::span<float> all) = 0;
  virtual void broadcast(std::span<float> data, int root) = 0;
  virtual void broadcast(std::span<double> data, int root) = 0;
  virtual void broadcast(std::span<std::byte> data, int root) = 0;
  virtual void barrier() = 0;
  // Ends every rank of the job with `code` (MPI_Abort): for an error on one rank, which would
  // otherwise leave the others waiting in a collective forever.
  [[noreturn]] virtual void abort(int code) = 0;

  // True on every rank when `flag` is true on any.
  bool any(bool flag);
};

// One process: size 1, rank 0; sums and broadcasts leave the data as it is.
std::unique_ptr<Communicator> local_communicator();
// See the header comment. Throws pony::Error when MPI fails to initialise.
std::unique_ptr<Communicator> make_communicator();
bool mpi_built();               // the library was built with MPI
bool launched_by_mpi();         // the environment of an MPI launcher is present
}  // namespace pony::train
