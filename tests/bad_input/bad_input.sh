#!/usr/bin/env bash
# bad_input.sh PONY MAKE_INPUTS WORKDIR: every bad input makes `pony` exit with status 2 within
# 60 s, print a message naming the bad file (and the field, where the format has fields), and
# leave no output file behind. The valid inputs come from MAKE_INPUTS (make_inputs.cpp); each
# case breaks one of them. Needs only coreutils (no Python).
# TODO(issue 9): config files with unknown keys / wrong types through `pony train --config`
# once it exists (RunConfig is covered through the library in run_config_errors_test.cpp), and
# a model path that is not a checkpoint (`pony train --resume`, `pony eval --model`).
set -uo pipefail
pony="$1"; make_inputs="$2"; work="$3"
rm -rf "$work"; mkdir -p "$work"
"$make_inputs" "$work/ok" >/dev/null || { echo "FAIL: cannot make the valid inputs"; exit 1; }
ok="$work/ok"
fail=0; n=0
out="$work/stdout"; err="$work/stderr"

# expect NAME OUTDIR PATTERN... -- ARGS...: pony ARGS exits 2, stderr holds every PATTERN (fixed
# strings, case-insensitive) and OUTDIR (if not "-") holds no file afterwards.
expect() {
  local name="$1" outdir="$2"; shift 2
  local patterns=()
  while [ "$1" != "--" ]; do patterns+=("$1"); shift; done
  shift
  n=$((n + 1))
  timeout -k 5 60 "$pony" "$@" >"$out" 2>"$err"
  local got=$?
  local bad=""
  [ "$got" -eq 124 ] || [ "$got" -eq 137 ] && bad="timed out (hang)"
  [ -z "$bad" ] && [ "$got" -ne 2 ] && bad="exit status $got, expected 2"
  for p in "${patterns[@]}"; do
    [ -z "$bad" ] && ! grep -qiF -- "$p" "$err" && bad="message lacks '$p'"
  done
  if [ -z "$bad" ] && [ "$outdir" != "-" ] && [ -e "$outdir" ] && [ -n "$(find "$outdir" -type f | head -1)" ]; then
    bad="left output behind: $(find "$outdir" -type f | head -3 | tr '\n' ' ')"
  fi
  if [ -n "$bad" ]; then
    echo "FAIL: $name: $bad"; echo "  pony $*"; sed 's/^/  | /' "$err" | head -8; fail=1
  else
    echo "ok:   $name -> 2: $(head -c 160 "$err" | tr '\n' ' ')"
  fi
}

# Byte-level corruption helpers.
truncate_to() { head -c "$2" "$1" >"$3"; }
garbage() { head -c "$2" /dev/urandom >"$1"; }
# overwrite FILE OFFSET HEXBYTES: writes the bytes at OFFSET in place.
overwrite() { printf "$(echo "$3" | sed 's/\(..\)/\\x\1/g')" | dd of="$1" bs=1 seek="$2" conv=notrunc status=none; }

# ---- images for pony features --images (valid weights, one bad image each) --------------------
img="$work/img"; mkdir -p "$img"
truncate_to "$ok/images/a_rgb.png" 60 "$img/trunc_rgb.png"
cp "$ok/images/a_rgb.png" "$img/corrupt_rgb.png"; overwrite "$img/corrupt_rgb.png" 41 "deadbeefdeadbeefdeadbeefdeadbeef"
truncate_to "$ok/images/b_rgb.jpg" 200 "$img/trunc_rgb.jpg"
garbage "$img/garbage_rgb.jpg" 3000
# IHDR claiming 2^31-1 x 2^31-1 pixels (CRC left wrong: a decoder must refuse either way).
cp "$ok/images/a_rgb.png" "$img/absurd_rgb.png"; overwrite "$img/absurd_rgb.png" 16 "7fffffff7fffffff"
: >"$img/empty_rgb.png"
for f in trunc_rgb.png corrupt_rgb.png trunc_rgb.jpg garbage_rgb.jpg absurd_rgb.png empty_rgb.png; do
  expect "features image $f" "$work/feat_out" "$f" -- features --weights "$ok/vit.safetensors" --images "$img/$f" \
    --size 32 --out "$work/feat_out"
done
expect "features missing image" "$work/feat_out" "nope.png" -- features --weights "$ok/vit.safetensors" \
  --images "$img/nope.png" --out "$work/feat_out"

# ---- safetensors for pony features --weights ----------------------------------------------------
st="$work/st"; mkdir -p "$st"
w="$ok/vit.safetensors"; size=$(stat -c %s "$w")
truncate_to "$w" 4 "$st/short.safetensors"
truncate_to "$w" 200 "$st/trunc_header.safetensors"
truncate_to "$w" $((size - 100)) "$st/trunc_data.safetensors"
cp "$w" "$st/absurd_len.safetensors"; overwrite "$st/absurd_len.safetensors" 0 "ffffffffffffff7f"
cp "$w" "$st/huge_len.safetensors"; overwrite "$st/huge_len.safetensors" 0 "00e1f50500000000"   # 100,000,000
cp "$w" "$st/bad_json.safetensors"; overwrite "$st/bad_json.safetensors" 8 "5b5b5b5b"
garbage "$st/garbage.safetensors" 5000
for f in short trunc_header trunc_data absurd_len huge_len bad_json garbage; do
  expect "features weights $f" "$work/feat_out" "$f.safetensors" -- features --weights "$st/$f.safetensors" \
    --images "$ok/images/a_rgb.png" --size 32 --out "$work/feat_out"
done

# ---- pony prep: video and masks -----------------------------------------------------------------
vid="$work/vid"; mkdir -p "$vid"
garbage "$vid/garbage.mp4" 20000
truncate_to "$ok/video.avi" 300 "$vid/trunc.avi"
: >"$vid/empty.avi"
for f in garbage.mp4 trunc.avi empty.avi; do
  expect "prep video $f" "$work/prep_out" "$f" -- prep --video "$vid/$f" --masks "$ok/masks" --out "$work/prep_out" --quiet
done
expect "prep missing video" "$work/prep_out" "none.avi" -- prep --video "$vid/none.avi" --masks "$ok/masks" \
  --out "$work/prep_out" --quiet
expect "prep masks of the wrong size" "$work/prep_out" "0000.png" "32x32" -- prep --video "$ok/video.avi" \
  --masks "$ok/masks_small" --out "$work/prep_out" --quiet --min-length 2
m="$work/masks_bad"
for kind in trunc corrupt garbage; do
  rm -rf "$m"; cp -r "$ok/masks" "$m"
  case $kind in
    trunc) truncate_to "$ok/masks/0003.png" 50 "$m/0003.png" ;;
    corrupt) overwrite "$m/0003.png" 33 "0000000000000000000000000000000000000000" ;;
    garbage) garbage "$m/0003.png" 2000 ;;
  esac
  expect "prep mask $kind" "$work/prep_out" "0003.png" -- prep --video "$ok/video.avi" --masks "$m" \
    --out "$work/prep_out" --quiet --min-length 2
done
expect "prep missing mask folder" "$work/prep_out" "no_masks" -- prep --video "$ok/video.avi" --masks "$work/no_masks" \
  --out "$work/prep_out" --quiet

# ---- pony eval: option values are checked before any file is read --------------------------------
expect "eval --fit-angles negative" "$work/eval_out" "--fit-angles" -- eval --model "$work/none" --data "$work/none" \
  --out "$work/eval_out/metrics.json" --fit-angles -1
expect "eval --fit-lr without --fit-angles" "$work/eval_out" "--fit-lr needs --fit-angles" -- eval --model "$work/none" \
  --data "$work/none" --out "$work/eval_out/metrics.json" --fit-lr 0.1
expect "eval --fit-camera without --fit-angles" "$work/eval_out" "--fit-camera needs --fit-angles" -- eval \
  --model "$work/none" --data "$work/none" --out "$work/eval_out/metrics.json" --fit-camera 0.01
expect "eval --fit-camera negative" "$work/eval_out" "--fit-camera" -- eval --model "$work/none" --data "$work/none" \
  --out "$work/eval_out/metrics.json" --fit-angles 5 --fit-camera -0.01
expect "eval --fit-angles with --motion" "$work/eval_out" "do not combine" -- eval --model "$work/none" \
  --data "$work/none" --out "$work/eval_out/metrics.json" --fit-angles 5 --motion

# ---- controls: the valid inputs work, so the refusals above are about the broken file -----------
control() {  # control OUTDIR ARGS...: pony ARGS exits 0 and writes files into OUTDIR
  local outdir="$1"; shift
  n=$((n + 1))
  if timeout -k 5 120 "$pony" "$@" >"$out" 2>"$err" && [ -n "$(find "$outdir" -type f 2>/dev/null | head -1)" ]; then
    echo "ok:   control pony $1 on the valid inputs -> 0"
  else
    echo "FAIL: control pony $* did not succeed with output"; sed 's/^/  | /' "$err" | head -8; fail=1
  fi
}
control "$work/ctl_feat" features --weights "$ok/vit.safetensors" --images "$ok/images/a_rgb.png" --size 32 \
  --out "$work/ctl_feat"
control "$work/ctl_prep" prep --video "$ok/video.avi" --masks "$ok/masks" --out "$work/ctl_prep" --quiet --min-length 2 \
  --min-motion 0

echo "$n cases"
[ "$fail" -eq 0 ] && rm -rf "$work"
exit $fail
