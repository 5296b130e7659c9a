#!/usr/bin/env bash
# Compare `precess bench loop` with cyclictest (rt-tests) on this machine (SPEC §10: at
# 1 kHz, precess p99 lateness within 1.2x of cyclictest's, same machine, same run).
#
# Usage: benches/cyclictest_compare.sh [--cyclictest-only]
# Environment:
#   RATE_HZ     tick rate (default 1000; must divide 1e6, cyclictest takes whole µs)
#   DURATION_S  seconds per tool (default 20), whole seconds
#   PRECESS     precess binary (default target/release/precess; `cargo build --release`)
#   HIST_US     cyclictest histogram size in µs (default 2000; longer latencies overflow)
#   OUT_DIR     where the raw outputs go (default: a new temporary directory)
# Both tools run back to back with SCHED_FIFO 80 + mlockall (cyclictest: -m -p 80, which
# also holds /dev/cpu_dma_latency at 0; precess bench loop: RealtimeOptions::best_effort()).
# Needs root for the real-time settings; installs rt-tests and jq with apt if missing.
set -euo pipefail

RATE_HZ=${RATE_HZ:-1000}
DURATION_S=${DURATION_S:-20}
PRECESS=${PRECESS:-target/release/precess}
HIST_US=${HIST_US:-2000}
CYCLICTEST_ONLY=0
for arg in "$@"; do
  case $arg in
    --cyclictest-only) CYCLICTEST_ONLY=1 ;;
    -h | --help) sed -n '2,15p' "$0"; exit 0 ;;
    *) echo "unknown argument: $arg" >&2; exit 2 ;;
  esac
done

if ! [[ $RATE_HZ =~ ^[1-9][0-9]*$ ]] || (( 1000000 % RATE_HZ != 0 )); then
  echo "RATE_HZ=$RATE_HZ: must be a positive integer dividing 1000000" >&2; exit 2
fi
if ! [[ $DURATION_S =~ ^[1-9][0-9]*$ ]]; then
  echo "DURATION_S=$DURATION_S: must be a positive whole number of seconds" >&2; exit 2
fi
INTERVAL_US=$(( 1000000 / RATE_HZ ))
LOOPS=$(( RATE_HZ * DURATION_S ))

apt_install() { # $1 command, $2 Debian package
  command -v "$1" >/dev/null && return
  echo "installing $2 (for $1) ..." >&2
  local sudo=""
  [[ $(id -u) -eq 0 ]] || sudo=sudo
  $sudo apt-get install -y --no-install-recommends "$2" >/dev/null \
    || { $sudo apt-get update >/dev/null && $sudo apt-get install -y --no-install-recommends "$2" >/dev/null; }
}
apt_install cyclictest rt-tests
apt_install jq jq

OUT_DIR=${OUT_DIR:-$(mktemp -d -t cyclictest_compare.XXXXXX)}
mkdir -p "$OUT_DIR"

# --- cyclictest --------------------------------------------------------------------------
echo "cyclictest: $LOOPS loops at ${INTERVAL_US} µs (${DURATION_S} s) ..." >&2
cyclictest -m -p 80 -i "$INTERVAL_US" -l "$LOOPS" -q -h "$HIST_US" \
  --json="$OUT_DIR/cyclictest.json" >"$OUT_DIR/cyclictest.txt" 2>&1
# Percentile q: the first 1-µs bucket whose cumulative count reaches q * cycles; samples
# beyond the histogram (overflows) are counted in cycles, so a percentile that falls among
# them is reported as ">=HIST_US".
CT_ROW=$(jq -r --argjson hist "$HIST_US" '
  .thread["0"] as $t
  | ($t.histogram | to_entries | map({k: (.key | tonumber), v: .value}) | sort_by(.k)) as $h
  | [foreach $h[] as $e (0; . + $e.v; [$e.k, .])] as $cum
  | def pct(q): (first($cum[] | select(.[1] >= $t.cycles * q) | .[0]) // ">=\($hist)");
  "\(pct(0.5)) \(pct(0.99)) \($t.max) \($t.cycles) \($t.cycles - ($h | map(.v) | add // 0))"
' "$OUT_DIR/cyclictest.json")
read -r CT_P50 CT_P99 CT_MAX CT_CYCLES CT_OVERFLOWS <<<"$CT_ROW"

# --- precess bench loop ------------------------------------------------------------------
PR_P50=- PR_P99=- PR_MAX=- PR_TICKS=- PR_NOTE=""
if (( CYCLICTEST_ONLY )); then
  PR_NOTE="skipped (--cyclictest-only)"
elif [[ ! -x $PRECESS ]]; then
  PR_NOTE="not run: $PRECESS missing (cargo build --release, or set PRECESS)"
else
  echo "precess: bench loop at $RATE_HZ Hz for ${DURATION_S} s ..." >&2
  status=0
  "$PRECESS" bench loop --rate-hz "$RATE_HZ" --seconds "$DURATION_S" --json \
    >"$OUT_DIR/precess.json" 2>"$OUT_DIR/precess.stderr" || status=$?
  if (( status == 0 )); then
    read -r PR_P50 PR_P99 PR_MAX PR_TICKS <<<"$(jq -r \
      '"\(.lateness_us.p50) \(.lateness_us.p99) \(.lateness_us.max) \(.ticks)"' \
      "$OUT_DIR/precess.json")"
  else
    PR_NOTE="failed (exit $status): $(tail -n 1 "$OUT_DIR/precess.stderr")"
  fi
fi

# --- table -------------------------------------------------------------------------------
echo
echo "wake-up lateness at $RATE_HZ Hz, ${DURATION_S} s each, $(uname -r), $(nproc) CPUs"
printf '%-12s %10s %10s %12s %9s  %s\n' tool p50_us p99_us max_us samples note
printf '%-12s %10s %10s %12s %9s  %s\n' cyclictest "$CT_P50" "$CT_P99" "$CT_MAX" "$CT_CYCLES" \
  "$( (( CT_OVERFLOWS > 0 )) && echo "$CT_OVERFLOWS over ${HIST_US} µs")"
printf '%-12s %10s %10s %12s %9s  %s\n' precess "$PR_P50" "$PR_P99" "$PR_MAX" "$PR_TICKS" "$PR_NOTE"
if [[ $PR_P99 != - && $CT_P99 =~ ^[0-9]+$ && $CT_P99 -gt 0 ]]; then
  awk -v p="$PR_P99" -v c="$CT_P99" \
    'BEGIN { printf "p99 ratio precess/cyclictest: %.2f (SPEC target <= 1.2)\n", p / c }'
else
  echo "p99 ratio precess/cyclictest: n/a"
fi
echo "raw outputs: $OUT_DIR"
