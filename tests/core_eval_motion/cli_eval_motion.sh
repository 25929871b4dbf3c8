#!/usr/bin/env bash
# cli_eval_motion.sh PONY: `pony eval --motion` end to end: pony synth -> pony train --preset tiny
# (pretrain, stage 1, stage 2: the checkpoint holds the VAE) -> pony eval --motion, checking the
# motion keys of metrics.json; a pretrain-only checkpoint (no VAE) is refused with status 2 and
# leaves no metrics file; --samples without --motion is bad input.
set -uo pipefail
pony="$1"
dir="$(mktemp -d)"
trap 'rm -rf "$dir"' EXIT
fail() { echo "FAIL: $*"; exit 1; }

"$pony" synth --sequences 2 --test-sequences 2 --frames 6 --size 32 --seed 4 --out "$dir/data" --quiet \
  || fail "pony synth"
"$pony" train --preset tiny --data "$dir/data" --out "$dir/run" >"$dir/train.txt" 2>&1 \
  || { cat "$dir/train.txt"; fail "pony train"; }
"$pony" eval --model "$dir/run" --data "$dir/data" --out "$dir/metrics.json" --motion --samples 4 --seed 3 \
  --strength-samples 2 >/dev/null 2>"$dir/eval.txt" || { cat "$dir/eval.txt"; fail "pony eval --motion"; }
for key in mask_iou pck mcd mcd_static mcd_random mcd_recon motion_strength motion_strength_static \
           motion_strength_random motion_strength_recon motion_counts; do
  grep -q "\"$key\"" "$dir/metrics.json" || fail "metrics.json lacks $key"
done
# Every motion value is a finite number (JSON has no NaN: nlohmann writes null for one).
for key in mcd mcd_static mcd_random mcd_recon motion_strength motion_strength_static motion_strength_random \
           motion_strength_recon; do
  grep -Eq "\"$key\": [0-9.eE+-]+,?$" "$dir/metrics.json" || fail "$key is not a number: $(grep "\"$key\"" "$dir/metrics.json")"
done
grep -q '"samples": 4' "$dir/metrics.json" || fail "motion_counts.samples is not 4"

"$pony" train --preset tiny --phase pretrain --data "$dir/data" --out "$dir/pre" >/dev/null 2>&1 || fail "pretrain"
"$pony" eval --model "$dir/pre" --data "$dir/data" --out "$dir/m2.json" --motion 2>"$dir/err.txt"
[ $? -eq 2 ] && grep -q "checkpoint" "$dir/err.txt" && grep -q "VAE" "$dir/err.txt" \
  || fail "a checkpoint without VAE: $(cat "$dir/err.txt")"
[ ! -e "$dir/m2.json" ] || fail "a refused --motion eval left a metrics file"
"$pony" eval --model "$dir/run" --data "$dir/data" --out "$dir/m3.json" --samples 3 2>"$dir/err.txt"
[ $? -eq 2 ] || fail "--samples without --motion was not refused with status 2"
echo "ok: eval --motion keys, no-VAE refusal, bad options"
