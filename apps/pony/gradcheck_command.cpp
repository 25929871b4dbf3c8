// gradcheck_command.cpp: `pony gradcheck`, compiled in double precision (pony::f64).
// Runs every registered case; prints a table, or one JSON object per line with --json.
#include <cstdio>
#include <nlohmann/json.hpp>
#include <string>

#include "autodiff/cases/cases.h"
#include "core/model/cases/model_cases.h"
#include "nn/cases/layer_cases.h"
#include "render/cases/cases.h"
#include "render/cases/geometry_cases.h"
#include "cli.h"

namespace pony::cli {

int gradcheck_main(const std::vector<std::string>& argv) {
  if (help_requested(argv)) {
    std::printf(
        "usage: pony gradcheck [--json] [--filter SUBSTRING] [--list]\n"
        "Checks the analytic gradient of every registered op and module against five-point central\n"
        "finite differences in double precision. A case passes when every gradient element has\n"
        "relative error |a-b|/max(|a|+|b|,1e-12) <= 1e-6 (or lies under the difference quotient's\n"
        "round-off floor). Exit status 1 when any case fails.\n");
    return 0;
  }
  Args args(argv, {"json", "list"}, {"filter"}, "gradcheck");
  args.reject_positional();
  const std::string filter = args.get("filter").value_or("");
  GradcheckRegistry reg;
  register_autodiff_cases(reg);
  register_nn_cases(reg);
  register_render_cases(reg);
  register_render_geometry_cases(reg);
  register_model_cases(reg);

  const bool json = args.has("json");
  int total = 0, failed = 0;
  double worst_rel = 0, worst_abs = 0;
  if (!json && !args.has("list"))
    std::printf("%-44s %-34s %11s %11s %s\n", "case", "shapes", "max_abs", "max_rel", "ok");
  for (const auto& c : reg) {
    if (!filter.empty() && c.name.find(filter) == std::string::npos) continue;
    if (args.has("list")) {
      std::printf("%s\n", c.name.c_str());
      continue;
    }
    GradcheckResult res = gradcheck(c);
    ++total;
    if (!res.ok) ++failed;
    worst_rel = std::max(worst_rel, res.max_rel_err);
    worst_abs = std::max(worst_abs, res.max_abs_err);
    if (json) {
      nlohmann::json j = {{"name", res.name},       {"shapes", res.shapes},       {"max_abs_err", res.max_abs_err},
                          {"max_rel_err", res.max_rel_err}, {"checked", res.checked}, {"ok", res.ok}};
      if (!res.error.empty()) j["error"] = res.error;
      std::printf("%s\n", j.dump().c_str());
    } else {
      std::printf("%-44s %-34s %11.3e %11.3e %s%s%s\n", res.name.c_str(), res.shapes.c_str(), res.max_abs_err,
                  res.max_rel_err, res.ok ? "pass" : "FAIL", res.error.empty() ? "" : "  ", res.error.c_str());
    }
    std::fflush(stdout);
  }
  if (args.has("list")) return 0;
  if (json) {
    std::printf("%s\n", nlohmann::json({{"summary", true}, {"cases", total}, {"failed", failed},
                                        {"worst_rel_err", worst_rel}, {"worst_abs_err", worst_abs}})
                            .dump()
                            .c_str());
  } else {
    std::printf("\n%d cases, %d failed, worst relative error %.3e, worst absolute error %.3e\n", total, failed,
                worst_rel, worst_abs);
  }
  return failed ? 1 : 0;
}

}  // namespace pony::cli
