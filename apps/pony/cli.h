// cli.h: the pony CLI's subcommand table and a small argument parser shared by subcommands.
// Subcommands return the process exit status: 0 ok, 1 internal failure, 2 bad input.
#pragma once
#include <map>
#include <optional>
#include <string>
#include <vector>

namespace pony::cli {

// Parsed "--key value", "--flag" and positional arguments. Unknown flags are errors.
class Args {
 public:
  // `flags` are options without a value, `options` take one value.
  Args(const std::vector<std::string>& argv, const std::vector<std::string>& flags,
       const std::vector<std::string>& options, const std::string& command);
  bool has(const std::string& name) const { return flag_.count(name) || value_.count(name); }
  std::optional<std::string> get(const std::string& name) const;
  int get_int(const std::string& name, int fallback) const;
  // A finite number (std::stod of the whole value); an error naming the option otherwise.
  double get_double(const std::string& name, double fallback) const;
  const std::vector<std::string>& positional() const { return positional_; }
  // For commands that take no positional arguments: an error naming the first one.
  void reject_positional() const;

 private:
  std::map<std::string, bool> flag_;
  std::map<std::string, std::string> value_;
  std::vector<std::string> positional_;
  std::string command_;
};

// Whether argv asks for the command's help (--help or -h anywhere).
bool help_requested(const std::vector<std::string>& argv);

int info_main(const std::vector<std::string>& args);
int bench_main(const std::vector<std::string>& args);
int prep_main(const std::vector<std::string>& args);  // in prep_command.cpp
int features_main(const std::vector<std::string>& args);
int eval_main(const std::vector<std::string>& args);  // in eval_command.cpp
int train_main(const std::vector<std::string>& args);  // in train_command.cpp
int synth_main(const std::vector<std::string>& args);  // in synth_command.cpp
int gradcheck_main(const std::vector<std::string>& args);  // in gradcheck_command.cpp (double precision)
int animate_main(const std::vector<std::string>& args);  // in animate_command.cpp
int sample_main(const std::vector<std::string>& args);  // in sample_command.cpp
int export_main(const std::vector<std::string>& args);  // in export_command.cpp

}  // namespace pony::cli
