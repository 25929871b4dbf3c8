#!/usr/bin/env bash
# cli_train_eval.sh PONY: the CLI path end to end on a tiny procedural dataset: pony synth ->
# pony train --preset tiny (a fresh run, then --resume of a finished run, then bad input) ->
# pony eval, checking the run directory and metrics.json.
set -uo pipefail
pony="$1"
dir="$(mktemp -d)"
trap 'rm -rf "$dir"' EXIT
fail() { echo "FAIL: $*"; exit 1; }

"$pony" synth --sequences 2 --test-sequences 1 --frames 5 --size 32 --seed 2 --out "$dir/data" --quiet \
  || fail "pony synth"
"$pony" train --preset tiny --data "$dir/data" --out "$dir/run" >"$dir/train.txt" 2>&1 \
  || { cat "$dir/train.txt"; fail "pony train"; }
for f in config.json log.jsonl plots/losses.png checkpoints/last; do
  [ -e "$dir/run/$f" ] || fail "run directory lacks $f"
done
lines=$(wc -l <"$dir/run/log.jsonl")
[ "$lines" -eq 60 ] || fail "log.jsonl has $lines lines, expected 60 (30 pretrain + 10 stage 1 + 20 stage 2)"
s2=$(grep -c '"phase":"stage2"' "$dir/run/log.jsonl")
[ "$s2" -eq 20 ] || fail "log.jsonl has $s2 stage-2 lines, expected 20"
grep '"phase":"stage2"' "$dir/run/log.jsonl" | grep -q '"teacher"' || fail "stage-2 log lines lack the teacher term"
# Stage 2 alone in a fresh run directory has no stage-1 checkpoint to start from.
"$pony" train --preset tiny --phase stage2 --data "$dir/data" --out "$dir/run4" 2>"$dir/err.txt"
[ $? -eq 2 ] && grep -q "stage-1" "$dir/err.txt" || fail "stage 2 without a stage-1 run: $(cat "$dir/err.txt")"
[ ! -e "$dir/run4" ] || fail "a refused stage-2 run left a run directory"
# A second run into the same directory without --resume is refused; with --resume it is done.
"$pony" train --preset tiny --data "$dir/data" --out "$dir/run" >/dev/null 2>&1
[ $? -eq 2 ] || fail "a second run into an existing run directory was not refused with status 2"
"$pony" train --preset tiny --data "$dir/data" --out "$dir/run" --resume >/dev/null 2>&1 || fail "resume of a finished run"
# Bad input: a missing dataset and an unknown config key name what is wrong.
"$pony" train --preset tiny --data "$dir/nowhere" --out "$dir/run2" 2>"$dir/err.txt"
[ $? -eq 2 ] && grep -q "nowhere" "$dir/err.txt" || fail "missing dataset: $(cat "$dir/err.txt")"
echo '{"sdf": {"widht": 3}}' >"$dir/bad.json"
"$pony" train --config "$dir/bad.json" --data "$dir/data" --out "$dir/run3" 2>"$dir/err.txt"
[ $? -eq 2 ] && grep -q "sdf.widht" "$dir/err.txt" || fail "unknown config key: $(cat "$dir/err.txt")"

"$pony" eval --model "$dir/run" --data "$dir/data" --out "$dir/metrics.json" >/dev/null 2>"$dir/eval.txt" \
  || { cat "$dir/eval.txt"; fail "pony eval"; }
for key in mask_iou pck velocity_error kp3d_error azimuth_error_deg counts; do
  grep -q "\"$key\"" "$dir/metrics.json" || fail "metrics.json lacks $key"
done
"$pony" eval --model "$dir/data" --data "$dir/data" --out "$dir/m2.json" 2>"$dir/err.txt"
[ $? -eq 2 ] || fail "a model path that is not a checkpoint was not refused with status 2"
[ ! -e "$dir/m2.json" ] || fail "a failed eval left a metrics file"
echo "ok: synth, train (60 steps), resume, bad input, eval"
