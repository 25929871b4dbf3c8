// gradcheck_render_geometry.cpp: runs the render geometry gradient-check cases through
// pony::gradcheck and prints one line per case; exit status 1 when any fails. Usage:
// gradcheck_render_geometry [filter-substring].
#include <cstdio>
#include <string>

#include "render/cases/geometry_cases.h"

int main(int argc, char** argv) {
  using namespace pony;
  const std::string filter = argc > 1 ? argv[1] : "";
  GradcheckRegistry reg;
  register_render_geometry_cases(reg);
  int passed = 0, failed = 0;
  double worst = 0;
  for (const auto& c : reg) {
    if (!filter.empty() && c.name.find(filter) == std::string::npos) continue;
    const GradcheckResult res = gradcheck(c);
    (res.ok ? passed : failed)++;
    worst = std::max(worst, res.max_rel_err);
    std::printf("%-56s %-40s %6lld %11.3e %s%s%s\n", res.name.c_str(), res.shapes.c_str(), (long long)res.checked,
                res.max_rel_err, res.ok ? "pass" : "FAIL", res.error.empty() ? "" : "  ", res.error.c_str());
    std::fflush(stdout);
  }
  std::printf("worst relative error %.3e\n%d passed, %d failed\n", worst, passed, failed);
  return failed ? 1 : 0;
}
