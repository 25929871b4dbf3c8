// bench_command.cpp: `pony bench`: placeholder until the benchmark suite lands.
#include <cstdio>

#include "cli.h"

namespace pony::cli {
int bench_main(const std::vector<std::string>& argv) {
  for (auto& a : argv)
    if (a == "--help" || a == "-h") {
      std::printf("usage: pony bench [--json]\nThe benchmark suite (not yet available in this build).\n");
      return 0;
    }
  Args args(argv, {"json"}, {}, "bench");
  std::printf("no benchmarks yet\n");
  return 0;
}
}  // namespace pony::cli
