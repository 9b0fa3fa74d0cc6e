#!/usr/bin/env bash
# Side-by-side median time per image of `partloc locate --bop` (CAD mesh as the only model) and
# Open3D's tuned pipeline (`o3d_baseline.py bop --preset tuned`: FPFH RANSAC against 12 rendered
# views) on the same BOP set, one after the other in one run, so that both see the same machine.
# Both write BOP results CSVs; the recalls are printed by `partloc eval`.
#
# Needs the peers venv (see ../shared/peers/README.md); PEERS_PY=/path/to/python overrides the
# default ~/peers-venv/bin/python. Usage: scripts/bench_bop_vs_open3d.sh [SET ...]
set -euo pipefail
cd "$(dirname "$0")/.."
bench="${PARTLOC_BENCH:-$(realpath -m ../shared/bench)}"
peers="$(realpath -m ../shared/peers)"
py="${PEERS_PY:-$HOME/peers-venv/bin/python}"
out="${TMPDIR:-/tmp}/partloc-bop-bench"
mkdir -p "$out"
cargo build --release --quiet
bin=target/release/partloc
for set in "${@:-relay_single_v1 parts_single_v1}"; do
  for s in $set; do
    "$bin" locate --bop "$bench/$s" --out "$out/$s.partloc.csv" 2>/dev/null
    "$py" "$peers/o3d_baseline.py" bop "$bench/$s" --preset tuned --out "$out/$s.o3d.csv" >/dev/null 2>&1
    ours=$("$bin" eval --bop "$bench/$s" --results "$out/$s.partloc.csv" 2>&1 |
      sed -n 's/.*median time per image \([0-9.]*\) s.*/\1/p')
    theirs=$("$bin" eval --bop "$bench/$s" --results "$out/$s.o3d.csv" 2>&1 |
      sed -n 's/.*median time per image \([0-9.]*\) s.*/\1/p')
    r_ours=$("$bin" eval --bop "$bench/$s" --results "$out/$s.partloc.csv" 2>&1 | awk '$1 == "all" {print $7}')
    r_theirs=$("$bin" eval --bop "$bench/$s" --results "$out/$s.o3d.csv" 2>&1 | awk '$1 == "all" {print $7}')
    ratio=$(awk -v a="$ours" -v b="$theirs" 'BEGIN { printf "%.1f", b / a }')
    printf '%-18s partloc %6.3f s/image (recall 5deg5mm %s %%)   open3d tuned %6.3f s/image (%s %%)   ratio %sx\n' \
      "$s" "$ours" "$r_ours" "$theirs" "$r_theirs" "$ratio"
  done
done
