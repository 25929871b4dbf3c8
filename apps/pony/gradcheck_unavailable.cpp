// gradcheck_unavailable.cpp: `pony gradcheck` in a build configured with -DPONY_GRADCHECK_CLI=OFF
// (the sanitizer pass of scripts/test), which leaves out the double-precision libraries it needs.
#include <string>
#include <vector>

#include "autodiff/error.h"
#include "cli.h"

namespace pony::cli {

int gradcheck_main(const std::vector<std::string>&) {
  PONY_CHECK(false, "pony gradcheck is not in this build (configured with -DPONY_GRADCHECK_CLI=OFF); ",
             "reconfigure with -DPONY_GRADCHECK_CLI=ON");
  return 2;
}

}  // namespace pony::cli
