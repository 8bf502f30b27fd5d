#!/usr/bin/env bash
# The workstation's soak (issue 16 §5): tofgate on the simulated patient under Xvfb for SECONDS,
# its resident memory (VmRSS) and open file descriptors sampled every 10 s from /proc; after
# WARMUP seconds (and up to 10 s before the end) RSS may grow by at most MAX_MB (5) and the
# descriptors not at all. Settings go
# to a temporary XDG_CONFIG_HOME (the operator's are not touched).
# Usage: scripts/soak_gui.sh BUILD_DIR SECONDS WARMUP_SECONDS [MAX_MB]
set -euo pipefail
BUILD=$(cd "${1:?usage: soak_gui.sh BUILD_DIR SECONDS WARMUP_SECONDS [MAX_MB]}" && pwd)
SECONDS_RUN=${2:?seconds}
WARMUP=${3:?warm-up seconds}
MAX_MB=${4:-5}
tmp=$(mktemp -d "${TMPDIR:-/tmp}/tofgate_soak_gui.XXXXXX")
trap 'rm -rf "$tmp"' EXIT
export XDG_CONFIG_HOME="$tmp/config" XDG_RUNTIME_DIR="$tmp/run"
mkdir -p "$XDG_CONFIG_HOME" "$XDG_RUNTIME_DIR" && chmod 700 "$XDG_RUNTIME_DIR"
xvfb-run -a -s "-screen 0 1600x1000x24" "$BUILD/app/tofgate" --source sim --quit-after "$SECONDS_RUN" \
  > "$tmp/out.log" 2> "$tmp/err.log" &
runner=$!
pid=""
for _ in $(seq 1 100); do
  for d in /proc/[0-9]*; do  # (no procps on a minimal Debian: read /proc directly)
    if [ "$(readlink "$d/exe" 2>/dev/null)" = "$BUILD/app/tofgate" ] &&
       [ "$(awk '/^PPid:/ {print $2}' "$d/status" 2>/dev/null)" = "$runner" ]; then pid=${d#/proc/}; break; fi
  done
  [ -n "$pid" ] && break
  sleep 0.1
done
[ -n "$pid" ] || { echo "soak_gui: tofgate did not start" >&2; cat "$tmp/err.log" >&2; exit 1; }
start=$(date +%s)
warm_rss=""; warm_fds=""; max_rss=0; max_fds=0
printf '%6s %10s %5s\n' "s" "rss_mb" "fds"
while kill -0 "$pid" 2>/dev/null; do
  sleep 10
  rss_kb=$(awk '/^VmRSS:/ {print $2}' "/proc/$pid/status" 2>/dev/null || true)
  [ -n "$rss_kb" ] || break
  fds=$(ls "/proc/$pid/fd" 2>/dev/null | wc -l)
  t=$(( $(date +%s) - start ))
  awk -v t="$t" -v r="$rss_kb" -v f="$fds" 'BEGIN { printf "%6d %10.1f %5d\n", t, r / 1024, f }'
  # From the warm-up to 10 s before the end: --quit-after's shutdown (settings written, the
  # views torn down) is not the steady state (the CI run of stop 25 sampled it: 12 -> 13 files).
  if [ "$t" -ge "$WARMUP" ] && [ "$t" -le $(( SECONDS_RUN - 10 )) ]; then
    [ -n "$warm_rss" ] || { warm_rss=$rss_kb; warm_fds=$fds; }
    [ "$rss_kb" -gt "$max_rss" ] && max_rss=$rss_kb
    [ "$fds" -gt "$max_fds" ] && max_fds=$fds
  fi
done
rc=0; wait "$runner" || rc=$?
[ "$rc" -eq 0 ] || { echo "soak_gui: tofgate exited $rc" >&2; tail -n 20 "$tmp/err.log" >&2; exit 1; }
[ -n "$warm_rss" ] || { echo "soak_gui: no sample after the warm-up" >&2; exit 1; }
growth_kb=$(( max_rss - warm_rss ))
awk -v s="$SECONDS_RUN" -v w="$WARMUP" -v a="$warm_rss" -v m="$max_rss" -v fa="$warm_fds" -v fm="$max_fds" 'BEGIN {
  printf "{\"soak\":\"gui\",\"seconds\":%d,\"warmup_s\":%d,\"rss_warm_mb\":%.2f,\"rss_max_mb\":%.2f,\"rss_growth_mb\":%.2f,\"fds_warm\":%d,\"fds_max\":%d}\n", s, w, a / 1024, m / 1024, (m - a) / 1024, fa, fm }'
tail -n 1 "$tmp/out.log"
[ "$growth_kb" -le $(( MAX_MB * 1024 )) ] || { echo "soak_gui: FAILED: RSS grew $((growth_kb / 1024)) MB after the warm-up (bound $MAX_MB MB)" >&2; exit 1; }
[ "$max_fds" -le "$warm_fds" ] || { echo "soak_gui: FAILED: open files grew from $warm_fds to $max_fds" >&2; exit 1; }
echo "soak_gui: passed"
