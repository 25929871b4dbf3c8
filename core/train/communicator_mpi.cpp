// communicator_mpi.cpp: the Communicator over MPI_COMM_WORLD (compiled only with PONY_MPI).
// MPI counts are int, so buffers are sent in chunks of at most 2^30 elements.
#include <mpi.h>

#include <algorithm>
#include <cstdio>

#include "autodiff/error.h"
#include "core/train/communicator.h"

namespace pony::train {

namespace {

constexpr size_t kChunk = size_t(1) << 30;

void check(int rc, const char* what) {
  if (rc == MPI_SUCCESS) return;
  char msg[MPI_MAX_ERROR_STRING];
  int len = 0;
  MPI_Error_string(rc, msg, &len);
  throw_error("MPI: ", what, " failed: ", std::string(msg, size_t(len)));
}

template <class T>
MPI_Datatype type_of();
template <>
MPI_Datatype type_of<float>() { return MPI_FLOAT; }
template <>
MPI_Datatype type_of<double>() { return MPI_DOUBLE; }
template <>
MPI_Datatype type_of<std::byte>() { return MPI_BYTE; }

class MpiCommunicator final : public Communicator {
 public:
  MpiCommunicator() {
    int inited = 0;
    MPI_Initialized(&inited);
    PONY_CHECK(!inited, "MPI: a second MPI communicator in one process");
    int provided = 0;
    // Only the calling thread makes MPI calls; the loader and the thread pool never do.
    check(MPI_Init_thread(nullptr, nullptr, MPI_THREAD_FUNNELED, &provided), "MPI_Init_thread");
    MPI_Comm_set_errhandler(MPI_COMM_WORLD, MPI_ERRORS_RETURN);
    MPI_Comm_size(MPI_COMM_WORLD, &size_);
    MPI_Comm_rank(MPI_COMM_WORLD, &rank_);
  }
  ~MpiCommunicator() override {
    int finalized = 0;
    MPI_Finalized(&finalized);
    if (!finalized) MPI_Finalize();
  }
  int size() const override { return size_; }
  int rank() const override { return rank_; }
  std::string kind() const override { return "mpi"; }

  void allreduce_sum(std::span<float> d) override { allreduce(d); }
  void allreduce_sum(std::span<double> d) override { allreduce(d); }
  void allgather(std::span<const float> mine, std::span<float> all) override {
    PONY_CHECK(all.size() == mine.size() * size_t(size_), "allgather: the output holds ", all.size(),
               " values, expected ", mine.size() * size_t(size_), " (", size_, " ranks x ", mine.size(), ")");
    PONY_CHECK(mine.size() <= kChunk, "allgather: ", mine.size(), " values per rank is more than 2^30");
    check(MPI_Allgather(mine.data(), int(mine.size()), MPI_FLOAT, all.data(), int(mine.size()), MPI_FLOAT,
                        MPI_COMM_WORLD),
          "MPI_Allgather");
  }
  void broadcast(std::span<float> d, int root) override { bcast(d, root); }
  void broadcast(std::span<double> d, int root) override { bcast(d, root); }
  void broadcast(std::span<std::byte> d, int root) override { bcast(d, root); }
  void barrier() override { check(MPI_Barrier(MPI_COMM_WORLD), "MPI_Barrier"); }
  [[noreturn]] void abort(int code) override {
    std::fflush(stdout);
    std::fflush(stderr);
    MPI_Abort(MPI_COMM_WORLD, code);
    std::_Exit(code);
  }

 private:
  template <class T>
  void allreduce(std::span<T> d) {
    for (size_t at = 0; at < d.size(); at += kChunk) {
      const int n = int(std::min(kChunk, d.size() - at));
      check(MPI_Allreduce(MPI_IN_PLACE, d.data() + at, n, type_of<T>(), MPI_SUM, MPI_COMM_WORLD), "MPI_Allreduce");
    }
  }
  template <class T>
  void bcast(std::span<T> d, int root) {
    PONY_CHECK(root >= 0 && root < size_, "broadcast: root ", root, " of ", size_, " ranks");
    for (size_t at = 0; at < d.size(); at += kChunk) {
      const int n = int(std::min(kChunk, d.size() - at));
      check(MPI_Bcast(d.data() + at, n, type_of<T>(), root, MPI_COMM_WORLD), "MPI_Bcast");
    }
  }
  int size_ = 1, rank_ = 0;
};

}  // namespace

std::unique_ptr<Communicator> mpi_communicator() { return std::make_unique<MpiCommunicator>(); }

}  // namespace pony::train
