#!/usr/bin/env bash
# install_and_embed.sh BUILD_DIR EXAMPLE_SRC WORK_DIR [CXX]: installs the build into a scratch
# prefix, then configures, builds and runs apps/simulator_example against it with find_package,
# in float (ponymation::ponymation) and double (ponymation::ponymation_f64). Exits non-zero if any
# step fails or the example's loss does not decrease.
set -euo pipefail
build="$1" example="$2" work="$3" cxx="${4:-c++}"
prefix="$work/prefix"
rm -rf "$work"
mkdir -p "$work"

echo "== install $build -> $prefix"
cmake --install "$build" --prefix "$prefix" >"$work/install.log"
config="$(find "$prefix" -name ponymationConfig.cmake -print -quit)"
[ -n "$config" ] || { echo "no ponymationConfig.cmake under $prefix"; exit 1; }
test -x "$prefix/bin/pony" || { echo "pony not installed"; exit 1; }
"$prefix/bin/pony" --help >/dev/null

echo "== configure $example against $prefix"
gen=()
command -v ninja >/dev/null && gen=(-G Ninja)
# ponymation_DIR points into the scratch prefix, so a stale system install cannot satisfy find_package.
cmake -S "$example" -B "$work/build" "${gen[@]}" -DCMAKE_BUILD_TYPE=Release -DCMAKE_CXX_COMPILER="$cxx" \
  -DCMAKE_PREFIX_PATH="$prefix" -Dponymation_DIR="$(dirname "$config")" >"$work/configure.log" ||
  { cat "$work/configure.log"; exit 1; }
echo "== build"
cmake --build "$work/build" >"$work/build.log" 2>&1 || { cat "$work/build.log"; exit 1; }
for exe in simulator_example simulator_example_f64; do
  echo "== run $exe"
  "$work/build/$exe"
done
