#!/usr/bin/env bash
# Side-by-side timing of `partloc locate` and the thesis pipeline in Open3D on the same D415
# files, in one run, so that both see the same machine load. Prints both medians and the ratio.
#
# Needs the peers venv (see ../shared/peers/README.md), by default at ~/peers-venv; override with
# PEERS_PY=/path/to/python. Usage: scripts/bench_vs_open3d.sh [RUNS]
set -euo pipefail
cd "$(dirname "$0")/.."
runs="${1:-15}"
data="${PARTLOC_DATA:-$(realpath -m ../shared/data)}"
peers="$(realpath -m ../shared/peers)"
py="${PEERS_PY:-$HOME/peers-venv/bin/python}"
cargo build --release --quiet
bin=target/release/partloc
# Model preparation stays outside the timed runs on both sides, as a robot cell does it once:
# Open3D's script reads and prepares its template before its timed loop, partloc loads the
# prepared .model file before its own (`bench --prepared`).
models="${TMPDIR:-/tmp}/partloc-bench-models"
mkdir -p "$models"
printf '%-40s %12s %12s %12s %8s %8s\n' "scene (template)" "partloc ms" "+crop ms" "open3d ms" "ratio" "+crop"
for pair in \
  "d415_template_scenes/scene_0:template1" \
  "d415_template_scenes/scene_1:template2" \
  "d415_x_sweep/scene_2:template1" \
  "d415_multi_template/scene_10:template3"; do
  scene="$data/clouds/${pair%%:*}_base_link.pcd"
  ply="$data/clouds/d415_templates/${pair##*:}.ply"
  model="$models/${pair##*:}.model"
  [ -f "$model" ] || "$bin" model prepare "$ply" --out "$model" >/dev/null 2>&1
  ours=$("$bin" bench --prepared --model "$model" --scene "$scene" --runs "$runs" 2>/dev/null |
    awk '$1 == "total" {print $3}')
  crop=$("$bin" bench --prepared --config config/d415_thesis_cell.toml --model "$model" --scene "$scene" \
    --runs "$runs" 2>/dev/null | awk '$1 == "total" {print $3}')
  theirs=$("$py" "$peers/o3d_baseline.py" pair --scene "$scene" --model "$ply" \
    --pass x 0.30 0.70 --pass y -0.10 0.35 --repeat "$runs" 2>/dev/null |
    sed -n 's/.*total pipeline \([0-9.]*\) s median.*/\1/p')
  ratio=$(awk -v a="$ours" -v b="$theirs" 'BEGIN { printf "%.1f", b * 1000 / a }')
  ratio_crop=$(awk -v a="$crop" -v b="$theirs" 'BEGIN { printf "%.1f", b * 1000 / a }')
  theirs_ms=$(awk -v b="$theirs" 'BEGIN { printf "%.1f", b * 1000 }')
  printf '%-40s %12s %12s %12s %7sx %7sx\n' "${pair%%:*} (${pair##*:})" "$ours" "$crop" \
    "$theirs_ms" "$ratio" "$ratio_crop"
done
echo "partloc: whole locate from the loaded scene cloud, template loaded once from its prepared .model file;"
echo "  first column without a crop box, +crop with the thesis work area (config/d415_thesis_cell.toml);"
echo "open3d: thesis pipeline (o3d_baseline.py pair, thesis preset) with the thesis pass-through crop, model preparation cached."
