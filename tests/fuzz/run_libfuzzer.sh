#!/usr/bin/env bash
# run_libfuzzer.sh [SECONDS] [TARGET...]: builds every tests/fuzz target as a libFuzzer binary
# with clang (-fsanitize=fuzzer,address,undefined; the libraries with fuzzer-no-link so that
# coverage reaches the parsers) in build-libfuzzer/, then runs each for SECONDS (default 60) on a
# copy of its committed corpus (tests/fuzz/corpus/<parser>), with a 2 GB RSS limit, a 512 MB
# single-allocation limit and a 10 s per-input timeout. Not part of CTest's default run.
# New interesting inputs stay in build-libfuzzer/fuzz-work/<parser>/corpus; crashes, leaks and
# timeouts are written there as crash-*/leak-*/timeout-* and make the script exit 1.
# Replay a finding with the plain driver: build/tests/fuzz/fuzz_<parser> --replay FILE.
# Environment: BUILD (default <repo>/build-libfuzzer), JOBS (ninja -j, default 2), CXX (clang++).
set -euo pipefail
repo="$(cd "$(dirname "$0")/../.." && pwd)"
secs="${1:-60}"; shift || true
build="${BUILD:-$repo/build-libfuzzer}"
all=(pmd psa dds skeleton_xml actor_xml box ground_truth run_config checkpoint image_header checkpoint_sidecar)
[ "$#" -gt 0 ] && targets=("$@") || targets=("${all[@]}")

cmake -S "$repo" -B "$build" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo -DCMAKE_CXX_COMPILER="${CXX:-clang++}" \
  -DPONY_SANITIZE=address,undefined -DPONY_LIBFUZZER=ON -DPONY_NATIVE=OFF \
  -DCMAKE_CXX_FLAGS="-fsanitize=fuzzer-no-link" >/dev/null
ninja -C "$build" -j"${JOBS:-2}" "${targets[@]/#/fuzz_}"

status=0
summary=()
for t in "${targets[@]}"; do
  work="$build/fuzz-work/$t"
  mkdir -p "$work/corpus"
  cp -n "$repo/tests/fuzz/corpus/$t/"* "$work/corpus/" 2>/dev/null || true
  log="$work/log.txt"
  echo "== fuzz_$t: $secs s"
  set +e
  (cd "$work" && ASAN_OPTIONS=detect_leaks=1:abort_on_error=1 UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1 \
     "$build/tests/fuzz/fuzz_$t" -max_total_time="$secs" -rss_limit_mb=2048 -malloc_limit_mb=512 -timeout=10 \
     -print_final_stats=1 corpus) >"$log" 2>&1
  rc=$?
  set -e
  execs="$(grep -m1 'stat::number_of_executed_units' "$log" | awk '{print $2}')"
  cov="$(grep -E '^#[0-9]+' "$log" | tail -1 | grep -oE 'cov: [0-9]+' || true)"
  findings="$(ls "$work" | grep -cE '^(crash|leak|timeout|oom|slow-unit)-' || true)"
  summary+=("fuzz_$t: rc=$rc executions=${execs:-?} ${cov:-} findings=$findings corpus=$(ls "$work/corpus" | wc -l)")
  if [ "$rc" -ne 0 ] || [ "$findings" -ne 0 ]; then status=1; tail -40 "$log"; fi
done
printf '%s\n' "${summary[@]}"
exit $status
