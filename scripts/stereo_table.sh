#!/usr/bin/env bash
# Regenerates the simulated-rig table of docs/stereo.md: per seed, the calibration from the
# simulated printed-board set, then the projected board at exhale and inhale triangulated with
# that calibration (and with the true rig, the floor set by the corner noise alone).
# Usage: scripts/stereo_table.sh [BUILD_DIR] [SEEDS...]   (prints Markdown rows on stdout)
set -euo pipefail
B=${1:-build}
shift || true
SEEDS=${*:-1 2 3 4 5 6}
CLI="$B/app/tofgate-cli"
W=$(mktemp -d)
trap 'rm -rf "$W"' EXIT
for seed in $SEEDS; do
  for phase in exhale inhale; do
    d="$W/s$seed$phase"
    "$CLI" simulate-stereo "$d" --seed "$seed" --phase "$phase" --noise-px 0.1 >/dev/null 2>&1
    if [ "$phase" = exhale ]; then
      "$CLI" stereo-calibrate "$d/calib" --board 9x6 --square-mm 40 --out "$W/stereo$seed.json" >"$W/cal.json" 2>/dev/null
    fi
    "$CLI" triangulate "$W/stereo$seed.json" "$d/left.png" "$d/right.png" --out "$d/c.csv" --truth "$d/corners_truth.csv" 2>/dev/null | tail -n1 >"$W/tri.json"
    "$CLI" triangulate "$d/rig_truth.json" "$d/left.png" "$d/right.png" --out "$d/t.csv" --truth "$d/corners_truth.csv" 2>/dev/null | tail -n1 >"$W/true.json"
    python3 - "$seed" "$phase" "$W/cal.json" "$W/stereo$seed.json" "$d/rig_truth.json" "$W/tri.json" "$W/true.json" <<'PY'
import json, math, sys
seed, phase = sys.argv[1], sys.argv[2]
cal = json.loads(open(sys.argv[3]).read().strip().splitlines()[-1])
a, b = json.load(open(sys.argv[4])), json.load(open(sys.argv[5]))
tri, true = json.load(open(sys.argv[6])), json.load(open(sys.argv[7]))
A, Bm = a["right_from_left"], b["right_from_left"]
tr = sum(A[r * 4 + c] * Bm[r * 4 + c] for r in range(3) for c in range(3))
rot = math.degrees(math.acos(max(-1.0, min(1.0, (tr - 1) / 2))))
dt = math.sqrt(sum((A[i] - Bm[i]) ** 2 for i in (3, 7, 11)))
print(f"| {seed} | {phase} | {cal['stereo_rms_px']:.3f} | {cal['epipolar_mean_px']:.3f} | {rot:.4f} | {dt:.2f} | "
      f"{tri['truth_matched']}/{tri['truth_visible']} | {tri['truth_rms_mm']:.3f} | {tri['truth_max_mm']:.3f} | {true['truth_rms_mm']:.3f} |")
PY
  done
done
