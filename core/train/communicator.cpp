// communicator.cpp: the single-process Communicator and the choice between it and MPI
// (communicator_mpi.cpp, compiled only when PONY_MPI is on).
#include "core/train/communicator.h"

#include <cstdlib>
#include <cstring>

#include "autodiff/error.h"

namespace pony::train {

#ifdef PONY_HAVE_MPI
std::unique_ptr<Communicator> mpi_communicator();  // communicator_mpi.cpp
#endif

namespace {

class LocalCommunicator final : public Communicator {
 public:
  int size() const override { return 1; }
  int rank() const override { return 0; }
  std::string kind() const override { return "local"; }
  void allreduce_sum(std::span<float>) override {}
  void allreduce_sum(std::span<double>) override {}
  void allgather(std::span<const float> mine, std::span<float> all) override {
    PONY_CHECK(all.size() == mine.size(), "allgather: the output holds ", all.size(), " values, expected ",
               mine.size(), " (1 rank)");
    if (!mine.empty() && mine.data() != all.data()) std::memmove(all.data(), mine.data(), mine.size_bytes());
  }
  void broadcast(std::span<float>, int root) override { check_root(root); }
  void broadcast(std::span<double>, int root) override { check_root(root); }
  void broadcast(std::span<std::byte>, int root) override { check_root(root); }
  void barrier() override {}
  [[noreturn]] void abort(int code) override { std::_Exit(code); }

 private:
  static void check_root(int root) { PONY_CHECK(root == 0, "broadcast: root ", root, " of a 1-rank communicator"); }
};

}  // namespace

Communicator::~Communicator() = default;

bool Communicator::any(bool flag) {
  if (size() == 1) return flag;
  double v = flag ? 1.0 : 0.0;
  allreduce_sum(std::span<double>(&v, 1));
  return v > 0;
}

std::unique_ptr<Communicator> local_communicator() { return std::make_unique<LocalCommunicator>(); }

bool mpi_built() {
#ifdef PONY_HAVE_MPI
  return true;
#else
  return false;
#endif
}

bool launched_by_mpi() {
  for (const char* v : {"OMPI_COMM_WORLD_SIZE", "PMI_SIZE", "PMIX_RANK"})
    if (std::getenv(v) != nullptr) return true;
  return false;
}

std::unique_ptr<Communicator> make_communicator() {
#ifdef PONY_HAVE_MPI
  if (launched_by_mpi()) return mpi_communicator();
#else
  // N copies of a build without MPI would each train alone and write the same run directory.
  for (const char* v : {"OMPI_COMM_WORLD_SIZE", "PMI_SIZE"})
    if (const char* n = std::getenv(v))
      PONY_CHECK(std::atoi(n) <= 1, "started by an MPI launcher with ", v, "=", n,
                 " ranks, but this build has no MPI (configure with -DPONY_MPI=ON and libopenmpi-dev)");
#endif
  return local_communicator();
}

}  // namespace pony::train
