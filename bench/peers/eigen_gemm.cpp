// eigen_gemm.cpp: the gemm_512 peer, Eigen 3's SGEMM parallelised with OpenMP. Not part of the
// build: torch_bench.py compiles it (-O3 -march=native -fopenmp) and runs it.
// Usage: eigen_gemm THREADS MIN_TIME MIN_REPS REPEAT   -> one JSON line like the other peers.
#include <Eigen/Core>
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <vector>

int main(int argc, char** argv) {
  const int threads = argc > 1 ? std::atoi(argv[1]) : 2;
  const double min_time = argc > 2 ? std::atof(argv[2]) : 0.5;
  const int min_reps = argc > 3 ? std::atoi(argv[3]) : 10;
  const int repeat = argc > 4 ? std::atoi(argv[4]) : 0;
  Eigen::setNbThreads(threads);
  const int n = 512;
  using Mat = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
  Mat a = Mat::Random(n, n), b = Mat::Random(n, n), c(n, n);
  using clock = std::chrono::steady_clock;
  auto once = [&] {
    const auto t0 = clock::now();
    c.noalias() = a * b;
    return std::chrono::duration<double>(clock::now() - t0).count();
  };
  const auto w0 = clock::now();
  for (int i = 0; i < 3 || std::chrono::duration<double>(clock::now() - w0).count() < 0.1; ++i) once();
  std::vector<double> ts;
  double total = 0;
  for (;;) {
    ts.push_back(once());
    total += ts.back();
    if (repeat > 0 ? int(ts.size()) >= repeat : (total >= min_time && int(ts.size()) >= min_reps) || total > 20)
      break;
  }
  std::sort(ts.begin(), ts.end());
  const double med = ts.size() % 2 ? ts[ts.size() / 2] : 0.5 * (ts[ts.size() / 2 - 1] + ts[ts.size() / 2]);
  std::printf(
      "{\"name\": \"gemm_512\", \"value\": %.3f, \"unit\": \"GFLOP/s\", "
      "\"peer\": \"eigen %d.%d.%d openmp %d threads\", "
      "\"median_ms\": %.4f, \"min_ms\": %.4f, \"reps\": %zu, \"check\": %.3f}\n",
      2.0 * n * n * n / med / 1e9, EIGEN_WORLD_VERSION, EIGEN_MAJOR_VERSION, EIGEN_MINOR_VERSION, Eigen::nbThreads(),
      med * 1e3, ts.front() * 1e3, ts.size(), double(c(0, 0)));
  return 0;
}
