// error.h: pony::Error, the one exception type the library throws for bad input or misuse.
// Messages name the op or file, the field, and what was expected. Independent of the scalar type.
#pragma once
#include <sstream>
#include <stdexcept>
#include <string>
#include <utility>

namespace pony {

class Error : public std::runtime_error {
 public:
  explicit Error(const std::string& what) : std::runtime_error(what) {}
};

// Builds a message from any streamable parts: throw_error("matmul: ", a.str(), " vs ", b.str()).
template <class... Parts>
[[noreturn]] void throw_error(Parts&&... parts) {
  std::ostringstream os;
  (os << ... << std::forward<Parts>(parts));
  throw Error(os.str());
}

}  // namespace pony

// PONY_CHECK(cond, parts...): throws pony::Error built from parts when cond is false.
#define PONY_CHECK(cond, ...)                 \
  do {                                        \
    if (!(cond)) ::pony::throw_error(__VA_ARGS__); \
  } while (0)
