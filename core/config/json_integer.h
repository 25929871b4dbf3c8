// json_integer.h: the one checked way to read an integer out of user-supplied JSON.
// nlohmann's get<int>() truncates 1.5 silently, wraps 4294967297, and on 1e300 is undefined
// behaviour (a float-to-int cast that overflows; libFuzzer found it in ground-truth files).
// Every parser of files a user can hand us reads its integers through here instead.
#pragma once
#include <cstdint>
#include <limits>
#include <optional>
#include <sstream>
#include <string>
#include <type_traits>

#include "autodiff/error.h"

namespace pony {

// The value as a T, or nullopt when it is not a JSON integer (floats such as 3.0 included:
// our writers never write them) or does not fit in T.
template <class T, class Json>
std::optional<T> json_integer(const Json& v) {
  static_assert(std::is_integral_v<T> && !std::is_same_v<T, bool>);
  if (v.is_number_unsigned()) {
    const uint64_t u = v.template get<uint64_t>();
    if (u > uint64_t(std::numeric_limits<T>::max())) return std::nullopt;
    return T(u);
  }
  if (v.is_number_integer()) {
    const int64_t i = v.template get<int64_t>();
    if constexpr (std::is_signed_v<T>) {
      if (i < int64_t(std::numeric_limits<T>::min()) || i > int64_t(std::numeric_limits<T>::max())) return std::nullopt;
    } else {
      if (i < 0 || uint64_t(i) > uint64_t(std::numeric_limits<T>::max())) return std::nullopt;
    }
    return T(i);
  }
  return std::nullopt;
}

// The value as a T, or a pony::Error "<where> must be an integer in [min, max], got <value>".
// `where` names the file and the field, e.g. "ground truth a.json: field 'camera.image_size'".
template <class T, class Json>
T require_json_integer(const Json& v, const std::string& where) {
  if (const auto r = json_integer<T>(v)) return *r;
  std::string got = v.dump();
  if (got.size() > 40) got = got.substr(0, 40) + "...";
  std::ostringstream os;
  os << where << " must be an integer in [" << +std::numeric_limits<T>::min() << ", "
     << +std::numeric_limits<T>::max() << "], got " << got;
  throw Error(os.str());
}

}  // namespace pony
