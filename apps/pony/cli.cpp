// cli.cpp: the argument parser of cli.h.
#include "cli.h"

#include <cmath>

#include "autodiff/error.h"

namespace pony::cli {

bool help_requested(const std::vector<std::string>& argv) {
  for (const auto& a : argv)
    if (a == "--help" || a == "-h") return true;
  return false;
}

void Args::reject_positional() const {
  PONY_CHECK(positional_.empty(), "pony ", command_, ": unexpected argument '", positional_.empty() ? "" : positional_[0],
             "' (see pony ", command_, " --help)");
}

Args::Args(const std::vector<std::string>& argv, const std::vector<std::string>& flags,
           const std::vector<std::string>& options, const std::string& command)
    : command_(command) {
  auto in = [](const std::vector<std::string>& v, const std::string& s) {
    for (auto& x : v)
      if (x == s) return true;
    return false;
  };
  for (size_t i = 0; i < argv.size(); ++i) {
    const std::string& a = argv[i];
    if (a.rfind("--", 0) == 0) {
      std::string key = a.substr(2), val;
      const auto eq = key.find('=');
      const bool inline_val = eq != std::string::npos;
      if (inline_val) {
        val = key.substr(eq + 1);
        key = key.substr(0, eq);
      }
      if (in(flags, key) && !inline_val) {
        flag_[key] = true;
      } else if (in(options, key)) {
        if (!inline_val) {
          PONY_CHECK(i + 1 < argv.size(), "pony ", command_, ": option --", key, " needs a value");
          val = argv[++i];
        }
        value_[key] = val;
      } else {
        throw_error("pony ", command_, ": unknown option --", key, " (see pony ", command_, " --help)");
      }
    } else {
      positional_.push_back(a);
    }
  }
}

std::optional<std::string> Args::get(const std::string& name) const {
  auto it = value_.find(name);
  if (it == value_.end()) return std::nullopt;
  return it->second;
}

int Args::get_int(const std::string& name, int fallback) const {
  auto v = get(name);
  if (!v) return fallback;
  try {
    size_t pos = 0;
    int x = std::stoi(*v, &pos);
    PONY_CHECK(pos == v->size(), "");
    return x;
  } catch (...) {
    throw_error("pony ", command_, ": --", name, " expects an integer, got '", *v, "'");
  }
}

double Args::get_double(const std::string& name, double fallback) const {
  auto v = get(name);
  if (!v) return fallback;
  size_t pos = 0;
  double x = 0;
  try {
    x = std::stod(*v, &pos);
  } catch (...) {
    pos = 0;
  }
  if (pos != v->size() || !std::isfinite(x)) throw_error("pony ", command_, ": --", name, " expects a number, got '", *v, "'");
  return x;
}

}  // namespace pony::cli
