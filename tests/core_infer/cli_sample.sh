#!/usr/bin/env bash
# cli_sample.sh PONY MAKE_CHECKPOINTS WORKDIR: `pony sample` end to end on tiny random-weight
# checkpoints (MAKE_CHECKPOINTS writes WORKDIR/ck/vae and WORKDIR/ck/novae): the files it
# writes, the same bytes for the same seed, and bad input refused with status 2 naming the
# problem and leaving no output behind.
set -uo pipefail
pony="$1"; make="$2"; work="$3"
rm -rf "$work"; mkdir -p "$work"
trap 'rm -rf "$work"' EXIT
fail() { echo "FAIL: $*"; exit 1; }
"$make" "$work/ck" || fail "cannot make the checkpoints"

# expect_refusal PATTERN OUTDIR ARGS...: status 2, PATTERN (fixed string) on stderr, no OUTDIR.
expect_refusal() {
  local pattern="$1" outdir="$2"; shift 2
  timeout -k 5 60 "$pony" sample "$@" >"$work/out.txt" 2>"$work/err.txt"
  local got=$?
  [ "$got" -eq 2 ] || { cat "$work/err.txt"; fail "pony sample $* exited $got, expected 2"; }
  grep -qiF -- "$pattern" "$work/err.txt" || { cat "$work/err.txt"; fail "pony sample $* did not name '$pattern'"; }
  [ ! -e "$outdir" ] || fail "pony sample $* left $outdir behind"
  echo "ok:   refused: $(head -c 160 "$work/err.txt" | tr '\n' ' ')"
}

expect_refusal "$work/no-such-run" "$work/o1" --model "$work/no-such-run" --n 1 --out "$work/o1"
expect_refusal "train stage 2 first" "$work/o2" --model "$work/ck/novae" --n 1 --out "$work/o2"
expect_refusal "error: model $work/ck/novae/checkpoints/step_" "$work/o2" --model "$work/ck/novae" --n 1 --out "$work/o2"
expect_refusal "--fps expects a number" "$work/o3" --model "$work/ck/vae" --fps abc --out "$work/o3"
expect_refusal "--n 0" "$work/o4" --model "$work/ck/vae" --n 0 --out "$work/o4"
expect_refusal "--model and --out are required" "$work/o5" --n 2
expect_refusal "--strip 7" "$work/o7" --model "$work/ck/vae" --n 1 --strip 7 --out "$work/o7"

"$pony" sample --model "$work/ck/vae" --n 2 --frames 6 --seed 4 --fps 15 --out "$work/a" >/dev/null 2>"$work/err.txt" \
  || { cat "$work/err.txt"; fail "pony sample"; }
for f in samples.json sample_0.json sample_0.glb sample_1.json sample_1.glb; do
  [ -s "$work/a/$f" ] || fail "pony sample did not write $f"
done
[ -z "$(find "$work/a" -name '*.tmp*')" ] || fail "temporary files left behind"
head -c 4 "$work/a/sample_0.glb" | grep -q glTF || fail "sample_0.glb is not a binary glTF"
grep -q '"frames":6' "$work/a/sample_0.json" || fail "sample_0.json does not hold 6 frames"
grep -q '"chained": true' "$work/a/samples.json" || fail "6 frames > the tiny window of 4 were not chained"
"$pony" sample --model "$work/ck/vae" --n 2 --frames 6 --seed 4 --fps 15 --out "$work/b" >/dev/null 2>&1 \
  || fail "second pony sample"
for f in sample_0.json sample_0.glb sample_1.json sample_1.glb; do
  cmp -s "$work/a/$f" "$work/b/$f" || fail "$f differs between two runs with the same seed"
done

# --strip: one PNG per sample, the frames side by side.
"$pony" sample --model "$work/ck/vae" --n 1 --frames 3 --strip 32 --out "$work/s" >/dev/null 2>"$work/err.txt" \
  || { cat "$work/err.txt"; fail "pony sample --strip"; }
# PNG IHDR: width and height, big-endian, at bytes 16..23.
size="$(od -An -tu1 -j16 -N8 "$work/s/sample_0.png" | awk '{print $1*16777216+$2*65536+$3*256+$4 "x" $5*16777216+$6*65536+$7*256+$8}')"
[ "$size" = "96x32" ] || fail "sample_0.png is $size, expected 3 frames of 32 px side by side (96x32)"
grep -q '"strip": "sample_0.png"' "$work/s/samples.json" || fail "samples.json does not list the strip"

# pony export: a model directory without the optimizer state samples exactly as its checkpoint.
"$pony" export --model "$work/ck/vae" --out "$work/model" >/dev/null 2>"$work/err.txt" \
  || { cat "$work/err.txt"; fail "pony export"; }
ck="$(ls "$work"/ck/vae/checkpoints/step_*.safetensors | tail -n 1)"
[ -s "$work/model/model.safetensors" ] && [ -s "$work/model/model.json" ] || fail "pony export wrote no model"
[ "$(stat -c %s "$work/model/model.safetensors")" -lt "$(stat -c %s "$ck")" ] || fail "the model is not smaller than the checkpoint"
! grep -aq "optim.exp_avg" "$work/model/model.safetensors" || fail "the model holds optimizer state"
"$pony" sample --model "$work/model" --n 2 --frames 6 --seed 4 --fps 15 --out "$work/c" >/dev/null 2>&1 \
  || fail "pony sample from the exported model"
for f in sample_0.json sample_0.glb sample_1.json sample_1.glb; do
  cmp -s "$work/a/$f" "$work/c/$f" || fail "$f from the exported model differs from the checkpoint's"
done
printf 'x' | dd of="$work/model/model.safetensors" bs=1 seek=200 conv=notrunc status=none
expect_refusal "model.safetensors: corrupt" "$work/o6" --model "$work/model" --n 1 --out "$work/o6"
echo "ok: pony sample writes the listed files, the same bytes for the same seed, and refuses bad input"
echo "ok: pony export writes a smaller model directory that samples the same bytes; corruption is named"
