#!/usr/bin/env bash
# Fuzzing (issue 16 §3): builds the libFuzzer targets (fuzz/, clang-14, ASan + UBSan), makes a
# seed corpus per target from the real files in ../shared/data/real/ and from files the
# tofgate-cli of the main build writes, then runs each target for SECONDS (default 10).
# Fails on any crash, sanitizer report, leak or an input taking more than 1 s (-timeout=1).
# Usage: scripts/fuzz.sh MAIN_BUILD_DIR [SECONDS]   (make fuzz: random seeds, SECONDS each)
#        scripts/fuzz.sh MAIN_BUILD_DIR test        (make test: seed 1 and a fixed number of
#        runs per target, about 10 s each here - the same inputs on every machine, so a pass
#        here is a pass in CI; new exploration is make fuzz's job)
set -euo pipefail
BUILD=${1:?main build dir}
SECONDS_EACH=${2:-10}
ROOT=$(cd "$(dirname "$0")/.." && pwd)
BUILD=$(cd "$BUILD" && pwd)
FUZZ_BUILD=$BUILD/fuzz
DATA=${TOFGATE_SHARED_DATA_DIR:-$ROOT/../shared/data/real}
CLI=$BUILD/app/tofgate-cli

if [ ! -f "$FUZZ_BUILD/build.ninja" ]; then
  CC=clang-14 CXX=clang++-14 cmake -S "$ROOT/fuzz" -B "$FUZZ_BUILD" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo \
    -DCMAKE_C_COMPILER_LAUNCHER=ccache -DCMAKE_CXX_COMPILER_LAUNCHER=ccache >/dev/null
fi
cmake --build "$FUZZ_BUILD" -j "$(nproc)"

# Seeds: the real files, and small files of every format from the simulator (all three PCD
# encodings, both recording layouts' metadata, signals, markers, ROIs, gating, tracker).
SEEDS=$FUZZ_BUILD/seeds
rm -rf "$SEEDS"
mkdir -p "$SEEDS"/{pcd,recording,vxp,signals_csv,markers_csv,roi_json,tracker_csv,plus_sequence,igtl,prediction,dicom_rt,setup_json}
W=$FUZZ_BUILD/work
rm -rf "$W" && mkdir -p "$W"
"$CLI" simulate "$W/rec" --seconds 0.2 --markers --tracker --layout pcd >/dev/null 2>&1
for enc in ascii binary binary_compressed; do
  "$CLI" export-pcd "$W/rec" "$W/pcd_$enc" --encoding "$enc" >/dev/null 2>&1
  cp "$(ls "$W/pcd_$enc"/*.pcd | head -1)" "$SEEDS/pcd/sim_$enc.pcd"
done
cp "$DATA"/pcl/*.pcd "$SEEDS/pcd/" 2>/dev/null || true
"$CLI" simulate "$W/rec16" --seconds 0.2 --layout depth16 >/dev/null 2>&1
for r in rec rec16; do
  [ -f "$W/$r/tofgate.json" ] && { cat "$W/$r/tofgate.json"; printf '\0'; cat "$W/$r/timestamps.csv"; } >"$SEEDS/recording/$r.bin"
done
printf '{"format":"tofgate-recording","layout":"depth16","fps":25,"intrinsics":{"fx":10,"fy":10,"cx":4,"cy":3}}\0frame,t\n0,0.000000\n1,0.040000\n' >"$SEEDS/recording/min.bin"
cp "$DATA"/*.vxp "$SEEDS/vxp/"
"$CLI" signals "$W/rec" --out "$SEEDS/signals_csv/signals.csv" >/dev/null 2>&1 || true
head -c 20000 "$(ls "$DATA"/extmarker/*.csv | head -1)" >"$SEEDS/signals_csv/extmarker.csv"
printf 't,thorax_mm,abdomen_mm,gate\n0.00,170.5,180.25,1\n0.04,,180.5,0\n' >"$SEEDS/signals_csv/small.csv"
# The predictor: the simulator's signals and a breathing table with a gap and extreme values.
cp "$SEEDS/signals_csv/signals.csv" "$SEEDS/signals_csv/small.csv" "$SEEDS/prediction/" 2>/dev/null || true
awk 'BEGIN { print "t,a_mm,b_mm"; for (i = 0; i < 400; i++) { t = i * 0.04; if (i >= 200 && i < 240) continue;
  printf "%.2f,%.4f,%.4f\n", t, 5 * sin(t * 1.57) ^ 2, (i == 300 ? 1e308 : 2 * sin(t * 1.57)) } }' >"$SEEDS/prediction/wave.csv"
[ -f "$W/rec/markers.csv" ] && cp "$W/rec/markers.csv" "$SEEDS/markers_csv/"
printf 'id,x,y,z\n1,0.01,0.02,1.1\n2,-0.05,0.03,1.2\n3,0.1,0.1,1.05\n' >"$SEEDS/markers_csv/small.csv"
printf '{"rois":[{"name":"thorax","polygon":[[0.1,0.1],[0.5,0.1],[0.5,0.4]]},{"name":"abdomen","polygon":[[0.1,0.5],[0.5,0.5],[0.5,0.9],[0.1,0.9]]}]}' >"$SEEDS/roi_json/rois.json"
printf '{"abdomen":{"mode":"amplitude-percent","low":0,"high":30,"hysteresis_percent":5,"min_dwell_s":0.2},"thorax":{"mode":"phase","low":5.5,"high":0.8}}' >"$SEEDS/roi_json/gate.json"
printf '{"s":"\\ud83d\\ude00 \\u00e9","n":[1e308,-0.0,3.25e-7],"t":true,"z":null}' >"$SEEDS/roi_json/escapes.json"
cp "$DATA"/plus/*.mha "$SEEDS/plus_sequence/"
head -c 60000 "$DATA"/plus/*.mha >"$SEEDS/plus_sequence/head.igs.mha"
[ -f "$W/rec/tracker.csv" ] && head -c 30000 "$W/rec/tracker.csv" >"$SEEDS/tracker_csv/sim.csv"
printf 't_s,tool,status,x_mm,y_mm,z_mm,qw,qx,qy,qz,rms_mm\n0.000,Probe,ok,1.5,2.5,3.5,1,0,0,0,0.2\n0.050,Probe,missing,,,,,,,,\n' >"$SEEDS/tracker_csv/small.csv"
# OpenIGTLink: TRANSFORM, STATUS and TDATA messages as igtl-serve sends them (fuzz_igtl_seeds,
# built with OpenIGTLink's own message classes).
"$FUZZ_BUILD/fuzz_igtl_seeds" "$SEEDS/igtl"
# DICOM RT: a small structure set and plan (fuzz_dicom_seeds, DCMTK) and the head of the real plan;
# room.json / setup.json as simulate and setup write them.
"$FUZZ_BUILD/fuzz_dicom_seeds" "$SEEDS/dicom_rt"
head -c 4096 "$DATA/dicom/rtplan.dcm" >"$SEEDS/dicom_rt/rtplan_head.dcm"
"$CLI" simulate "$W/setup" --structure "$DATA/dicom/rtss.dcm" --plan "$DATA/dicom/rtplan.dcm" --seconds 0.5 \
  --shift-mm 3,-2,1 --rotate-deg 0.5,0,-1 >/dev/null 2>&1 || true
cp "$W/setup/room.json" "$W/setup/setup_truth.json" "$SEEDS/setup_json/" 2>/dev/null || true
printf '{"camera_from_room":[1,0,0,0,0,-1,0,0,0,0,-1,1.3,0,0,0,1],"residual_mm":0.2}' >"$SEEDS/setup_json/room_small.json"

# Inputs that once found a bug (fuzz/regressions/<target>/) stay in the seeds.
for d in "$ROOT"/fuzz/regressions/*/; do
  [ -d "$d" ] && cp "$d"* "$SEEDS/$(basename "$d")/"
done

status=0
for t in pcd recording vxp signals_csv markers_csv roi_json tracker_csv plus_sequence igtl prediction dicom_rt setup_json; do
  corpus=$FUZZ_BUILD/corpus/$t
  if [ "$SECONDS_EACH" = test ]; then corpus=$FUZZ_BUILD/corpus_test/$t; rm -rf "$corpus"; fi  # same start everywhere
  mkdir -p "$corpus"
  log=$FUZZ_BUILD/$t.log
  if [ "$SECONDS_EACH" = test ]; then
    case $t in
      pcd) n=1000 ;; recording|plus_sequence|prediction) n=3000 ;; vxp) n=6000 ;; signals_csv) n=15000 ;;
      markers_csv|dicom_rt) n=30000 ;; setup_json) n=50000 ;; igtl) n=80000 ;; tracker_csv) n=100000 ;; *) n=150000 ;;
    esac
    budget=(-seed=1 -runs=$n)
  else
    budget=(-max_total_time="$SECONDS_EACH")
  fi
  if "$FUZZ_BUILD/fuzz_$t" "${budget[@]}" -timeout=1 -rss_limit_mb=2048 -max_len=262144 \
      -print_final_stats=1 -artifact_prefix="$FUZZ_BUILD/crash_${t}_" "$corpus" "$SEEDS/$t" >"$log" 2>&1; then
    runs=$(grep -o 'stat::number_of_executed_units: *[0-9]*' "$log" | grep -o '[0-9]*$' || echo "?")
    cov=$(grep -o 'cov: [0-9]*' "$log" | tail -1 | grep -o '[0-9]*' || echo "?")
    printf 'fuzz %-14s ok: %8s executions (%s), coverage %s edges\n' "$t" "$runs" "${budget[*]}" "$cov"
  else
    echo "fuzz $t FAILED (log: $log); the input is in $FUZZ_BUILD/crash_${t}_*" >&2
    grep -E "ERROR|SUMMARY|runtime error|timeout|uncaught" "$log" | head -n 15 >&2 || tail -n 20 "$log" >&2
    status=1
  fi
done
exit $status
