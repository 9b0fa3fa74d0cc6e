#!/usr/bin/env bash
# Recall of `partloc locate --bop` (CAD mesh as the only model) on fresh BOP sets made by the
# benchmark's own generator (../shared/peers/bop_synth.py) with seeds, noise and distractors other
# than those of ../shared/bench: the closest stand-in for the held-back sets "of the same kind".
# Each set is generated once into $OUT (default ${TMPDIR:-/tmp}/partloc-peer-sets) and kept.
#
# Needs the peers venv (see ../shared/peers/README.md); PEERS_PY=/path/to/python overrides the
# default ~/peers-venv/bin/python. Usage: scripts/eval_peer_sets.sh
set -euo pipefail
cd "$(dirname "$0")/.."
data="${PARTLOC_DATA:-$(realpath -m ../shared/data)}"
peers="$(realpath -m ../shared/peers)"
py="${PEERS_PY:-$HOME/peers-venv/bin/python}"
out="${OUT:-${TMPDIR:-/tmp}/partloc-peer-sets}"
relay="$data/clouds/models/relay_cad_mesh_freecad_mm.ply"
mkdir -p "$out"
cargo build --release --quiet
bin=target/release/partloc
# name: generator arguments (relay_single_v1 is seed 101, clean, 2 distractors; parts_single_v1
# is seed 1 with the default D415 noise and no distractors).
# Parts other than the benchmark's: three meshes made here with Open3D's primitives (a plate with
# an off-centre peg, a small stepped block, a large bracket with a boss), none symmetric.
others="$out/other_part_meshes"
if [ ! -f "$others/big_bracket.ply" ]; then
  mkdir -p "$others"
  "$py" - "$others" <<'PY'
import sys
import open3d as o3d
out = sys.argv[1]
def box(x, y, z, at):
    m = o3d.geometry.TriangleMesh.create_box(x, y, z)
    return m.translate(at)
def cylinder(r, h, at):
    m = o3d.geometry.TriangleMesh.create_cylinder(r, h, resolution=24)
    return m.translate(at)
meshes = {
    "peg_plate": box(70, 40, 8, (-35, -20, 0)) + cylinder(6, 25, (15, 8, 20.5)),
    "small_block": box(30, 18, 12, (-15, -9, 0)) + box(10, 10, 8, (3, -7, 12)),
    "big_bracket": box(160, 60, 20, (-80, -30, 0)) + box(20, 60, 50, (60, -30, 20))
    + cylinder(10, 30, (-40, 0, 35)),
}
for name, m in meshes.items():
    m.compute_vertex_normals()
    o3d.io.write_triangle_mesh(f"{out}/{name}.ply", m)
PY
fi
sets=(
  "relay_clean_s103:--seed 103 --model $relay --distractors 2 --clean"
  "relay_clean_s105:--seed 105 --model $relay --distractors 2 --clean"
  "relay_noisy_s102:--seed 102 --model $relay --distractors 2"
  "relay_noisy_s104:--seed 104 --model $relay --distractors 2"
  "parts_s2:--seed 2"
  "parts_s5:--seed 5"
  "parts_distractors_s3:--seed 3 --distractors 2"
  "parts_noise2x_s4:--seed 4 --noise-b 0.003"
  "other_parts_s31:--seed 31 --model $others/peg_plate.ply --model $others/small_block.ply --model $others/big_bracket.ply"
)
printf '%-22s %8s %8s %10s %10s %8s\n' set targets found "5deg5mm%" "ADD-S%" "MSSD%"
for entry in "${sets[@]}"; do
  name="${entry%%:*}"
  args="${entry#*:}"
  dir="$out/$name"
  # shellcheck disable=SC2086 # the arguments are words
  [ -d "$dir/test" ] || "$py" "$peers/bop_synth.py" --out "$dir" --images 20 $args >/dev/null
  "$bin" locate --bop "$dir" --out "$dir/partloc.csv" 2>/dev/null
  "$bin" eval --bop "$dir" --results "$dir/partloc.csv" 2>&1 |
    awk -v n="$name" '$1 == "all" {printf "%-22s %8s %8s %10s %10s %8s\n", n, $2, $3, $7, $5, $8}'
done
echo "recall 5deg5mm: rotation < 5 deg and translation < 5 mm; the issue's recall takes the"
echo "symmetric bushing (parts object 3) by MSSD < 0.1 d instead (the MSSD column for it)."
