// bench_command.cpp: `pony bench`: placeholder until the benchmark suite lands.
#include <cstdio>

#include "cli.h"

namespace pony::cli {
int bench_main(const std::vector<std::string>& argv) {
  Args args(argv, {"json"}, {}, "bench");
  std::printf("no benchmarks yet\n");
  return 0;
}
}  // namespace pony::cli
