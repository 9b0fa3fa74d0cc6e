#!/usr/bin/env bash
# The sets the noise-aware decision was studied on, regenerated from their seeds with
# `partloc synth`, and the recall / false-positive figures of the README computed on them.
#
# Sets (CAD meshes of ../shared/bench: the relay, and the three parametric parts):
#   relay_astra_201   relay, Orbbec Astra profile (570 px, 0.75-1.2 m), 20 images
#   parts_astra_202   the three parts, Astra profile, 20 images each
#   absent_astra_203  distractors only, Astra profile, 100 images, every part searched in each
#   relay_x2_301      relay, D415 profile with twice its noise
#   relay_x3_302      relay, three times
#   parts_x2_303      the three parts, twice the noise
#   parts_x3_304      the three parts, three times
#   absent_d415_5, absent_d415_6   distractors only, D415 profile, 100 images each
# A pose is right within 5 deg / 5 mm, the rotationally symmetric bushing (object 3) by ADD-S
# under a tenth of its diameter. The limits (decision.noise_inlier_factor 2.5, the embedded band
# of four noise widths) were chosen on these sets; the CI test on fresh seeds
# (crates/partloc-locate/tests/fresh_seeds.rs, seeds 9000 and up) checks them on others.
#
# Usage: scripts/noise_sets.sh [EXTRA LOCATE ARGS...]  (LOCATE_BIN=path runs another build's
# locate on the same sets; OUT=dir keeps the sets, default
# ${TMPDIR:-/tmp}/partloc-noise-sets; e.g. `--config k0.toml` with decision.noise_inlier_factor
# = 0 for the fixed 3 mm).
set -euo pipefail
cd "$(dirname "$0")/.."
bench="${PARTLOC_BENCH:-$(realpath -m ../shared/bench)}"
out="${OUT:-${TMPDIR:-/tmp}/partloc-noise-sets}"
mkdir -p "$out"
cargo build --release --quiet
bin="$(pwd)/target/release/partloc"
# LOCATE_BIN: another build's binary for `locate` (to compare; the sets and the scoring stay this one's).
locate_bin="${LOCATE_BIN:-$bin}"
relay=(--model "$bench/relay_single_v1/models/obj_000001.ply" --model-units mm)
parts=(--model "$bench/parts_single_v1/models/obj_000001.ply"
  --model "$bench/parts_single_v1/models/obj_000002.ply"
  --model "$bench/parts_single_v1/models/obj_000003.ply" --model-units mm)

make_set() { # name images seed [synth args...]
  local name=$1 images=$2 seed=$3
  shift 3
  [ -f "$out/$name/test_targets_bop19.json" ] ||
    "$bin" synth "$@" --out "$out/$name" --images "$images" --seed "$seed" >/dev/null 2>&1
}
make_set relay_astra_201 20 201 "${relay[@]}" --sensor astra
make_set parts_astra_202 20 202 "${parts[@]}" --sensor astra
make_set absent_astra_203 100 203 "${parts[@]}" --sensor astra --mode absent
make_set relay_x2_301 20 301 "${relay[@]}" --noise-scale 2
make_set relay_x3_302 20 302 "${relay[@]}" --noise-scale 3
make_set parts_x2_303 20 303 "${parts[@]}" --noise-scale 2
make_set parts_x3_304 20 304 "${parts[@]}" --noise-scale 3
make_set absent_d415_5 100 5 "${parts[@]}" --mode absent
make_set absent_d415_6 100 6 "${parts[@]}" --mode absent

recall() { # name [locate args...]
  local name=$1
  shift
  "$locate_bin" locate --bop "$out/$name" --out "$out/$name.csv" "$@" >/dev/null 2>&1
  "$bin" eval --bop "$out/$name" --results "$out/$name.csv" --json 2>/dev/null | python3 -c '
import json, sys
d = json.load(sys.stdin)
name, symmetric = sys.argv[1], {3}
right = wrong = 0
for t in d["per_target"]:
    if t.get("rot_deg") is None:
        continue
    ok = (t["rot_deg"] < 5 and t["trans_mm"] < 5) or (
        t["obj_id"] in symmetric and t["adds_mm"] < 0.1 * t["diameter_mm"])
    right += ok
    wrong += not ok
n = d["overall"]["targets"]
print(f"{name:18s} right {right:3d} / {n:3d} = {right / n:.3f}, wrong {wrong}")
' "$name"
}
absent() { # name [locate args...]
  local name=$1
  shift
  "$locate_bin" locate --bop "$out/$name" --find 1 --find 2 --find 3 --out "$out/$name.csv" "$@" \
    >/dev/null 2>&1
  local poses
  poses=$(awk -F, 'NR > 1 && $4 > 0' "$out/$name.csv" | wc -l)
  echo "$name poses reported in $poses of 300 searches"
}
for s in relay_astra_201 parts_astra_202 relay_x2_301 relay_x3_302 parts_x2_303 parts_x3_304; do
  recall "$s" "$@"
done
for s in absent_astra_203 absent_d415_5 absent_d415_6; do
  absent "$s" "$@"
done
