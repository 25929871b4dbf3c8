// error_of.h: the message of the pony::Error that f() throws, or "" when it throws none.
#pragma once
#include <string>

#include "autodiff/error.h"

namespace pony::test {

template <class F>
std::string error_of(F&& f) {
  try {
    f();
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

}  // namespace pony::test
