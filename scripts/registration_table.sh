#!/usr/bin/env bash
# Regenerates the table of docs/registration.md: every correspondence strategy and marker
# limit on several simulated pairs (sigma 3 mm), with the ground-truth error.
# Usage: scripts/registration_table.sh [BUILD_DIR]   (prints Markdown rows on stdout)
set -euo pipefail
B=${1:-build}
CLI="$B/app/tofgate-cli"
W=$(mktemp -d)
trap 'rm -rf "$W"' EXIT
row() {  # pair label, strategy label, json
  python3 - "$1" "$2" "$3" <<'PY'
import json, sys
p, s, j = sys.argv[1], sys.argv[2], json.loads(sys.argv[3])
f = lambda k: "%.2f" % j[k] if j.get(k) is not None else "-"
ch = j.get("correspondence_histogram", [])
ones = ch[1] / max(1, sum(ch[1:])) if len(ch) > 1 else 0
print(f"| {p} | {s} | {f('before_truth_mean_mm')} | {f('truth_mean_mm')} | {f('truth_p95_mm')} | {f('distance_mean_mm')} | {f('distance_p95_mm')} | {f('marker_assignment_error_mm')} | {100*ones:.0f} % | {f('seconds')} |")
PY
}
for pair in "1:" "2:" "3:" "1:--far" "2:--far"; do
  seed=${pair%%:*}; far=${pair#*:}
  d="$W/p$seed$far"
  "$CLI" simulate-pair "$d" --seed "$seed" --noise-mm 3 --plain $far >/dev/null
  label="seed $seed${far:+ far}"
  common=("$d/source.pcd" "$d/target.pcd" --out "$d/r.pcd" --source-markers "$d/markers_source.csv"
          --target-markers "$d/markers_target.csv" --truth "$d/source_truth.pcd" --report "$d/rep.json")
  for s in euclidean normal-shooting; do
    "$CLI" register "${common[@]}" --correspondence $s >/dev/null 2>&1
    row "$label" "$s" "$(cat "$d/rep.json")"
  done
  for s in static-markers dynamic-markers; do
    for lim in "radius-percent 5" "radius-percent 10" "radius-percent 15" "knn-percent 5" "knn-percent 10" "knn-percent 15"; do
      "$CLI" register "${common[@]}" --correspondence $s --${lim% *} ${lim#* } >/dev/null 2>&1
      row "$label" "$s, ${lim% *} ${lim#* } %" "$(cat "$d/rep.json")"
    done
  done
done
