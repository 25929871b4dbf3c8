#!/usr/bin/env bash
# cli_help.sh PONY: every subcommand answers --help with status 0 and prints a usage line; an
# unknown command or option is bad input: status 2 and a message naming it on stderr.
set -uo pipefail
pony="$1"
fail=0
out="$(mktemp)"; err="$(mktemp)"
trap 'rm -f "$out" "$err"' EXIT

expect() {  # expect STATUS PATTERN ARGS...: run pony ARGS, check status and that PATTERN is printed
  local want="$1" pattern="$2"; shift 2
  "$pony" "$@" >"$out" 2>"$err"
  local got=$?
  if [ "$got" -ne "$want" ]; then
    echo "FAIL: pony $* exited $got, expected $want"; sed 's/^/  | /' "$out" "$err"; fail=1; return
  fi
  if ! grep -qi -- "$pattern" "$out" "$err"; then
    echo "FAIL: pony $* did not print '$pattern'"; sed 's/^/  | /' "$out" "$err"; fail=1; return
  fi
  echo "ok:   pony $* -> $got"
}

expect 0 "usage" --help
expect 0 "usage" -h
for cmd in info gradcheck bench features prep synth train eval sample animate export; do
  expect 0 "usage: pony $cmd" "$cmd" --help
done
expect 2 "unknown command 'no-such-command'" no-such-command
expect 2 "usage" # no command at all
expect 2 "unknown option --no-such-option" info --no-such-option
expect 2 "unknown option --no-such-option" gradcheck --no-such-option
expect 2 "unknown option --no-such-option" bench --no-such-option
expect 2 "unknown option --no-such-option" features --no-such-option
expect 2 "unknown option --no-such-option" synth --no-such-option
expect 2 "unknown option --no-such-option" prep --no-such-option
expect 2 "unknown option --no-such-option" train --no-such-option
expect 2 "unknown option --no-such-option" eval --no-such-option
expect 2 "unknown option --no-such-option" sample --no-such-option
expect 2 "unknown option --no-such-option" animate --no-such-option
expect 2 "expects an integer\|needs a value\|unknown option" gradcheck --filter
exit $fail
