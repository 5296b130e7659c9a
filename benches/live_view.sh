#!/usr/bin/env bash
# What the live view costs (docs/live-view.md, "Speed"): the same runs without and with a
# Foxglove client subscribed to every topic (tests/live/client.mjs `watch`, started first so
# it subscribes as soon as the server listens), alternated ROUNDS times.
#
#  - virtual time: ticks per second of wall time (goal: at most 10 % lost with the client);
#  - real time: the tick's work p99 and the lateness p99 (goal: work p99 + <= 1 us).
#
# Usage: benches/live_view.sh
# Environment:
#   PRECESS     precess binary (default target/release/precess; `cargo build --release`)
#   ROUNDS      pairs of runs per mode (default 3); the medians are reported
#   CYCLES      waveform cycles of the virtual-time runs (default 20: 1.2 M ticks at 1 kHz)
#   REAL_S      seconds of the real-time runs (default 20)
#   OUT_DIR     where the logs and JSON summaries go (default: a new temporary directory)
# Needs node and npm (tests/live/setup.sh installs the client under target/live-client).
set -euo pipefail
cd "$(dirname "$0")/.."
PRECESS=${PRECESS:-target/release/precess}
ROUNDS=${ROUNDS:-3}
CYCLES=${CYCLES:-20}
REAL_S=${REAL_S:-20}
OUT_DIR=${OUT_DIR:-$(mktemp -d)}
mkdir -p "$OUT_DIR"
PORT=${PORT:-18765}
[ -x "$PRECESS" ] || { echo "build first: cargo build --release ($PRECESS missing)" >&2; exit 2; }
client_dir=$(bash tests/live/setup.sh | tail -1)
# The default job, longer (virtual time) or the same (real time, --duration REAL_S).
long="$OUT_DIR/long.toml"
printf 'include = "%s"\n[waveform]\ncycles = %s\n' "$PWD/config/sim.toml" "$CYCLES" > "$long"

# run MODE(virtual|real) LIVE(0|1) N -> JSON summary in $OUT_DIR/MODE-LIVE-N.json
run() {
  local mode=$1 live=$2 n=$3 out="$OUT_DIR/$1-$2-$3"
  local args=(run --json --log "$out.mcap")
  if [ "$mode" = virtual ]; then args+=("$long" --virtual-time); else args+=(config/sim.toml --duration "$REAL_S"); fi
  if [ "$live" = 1 ]; then
    # The client starts first (node's own start-up must not land in the measurement) and
    # connects as soon as the server listens.
    node "$client_dir/client.mjs" watch "ws://127.0.0.1:$PORT" $((REAL_S + 120)) > "$out.client.json" &
    local client=$!
    sleep 1
    "$PRECESS" "${args[@]}" --live="127.0.0.1:$PORT" -q > "$out.json"
    wait "$client"
  else
    "$PRECESS" "${args[@]}" -q > "$out.json"
  fi
}

median() { sort -g | awk '{a[NR]=$1} END {print (NR%2 ? a[(NR+1)/2] : (a[NR/2]+a[NR/2+1])/2)}'; }
field() { python3 -c "import json,sys; d=json.load(open(sys.argv[1])); print(eval(sys.argv[2]))" "$1" "$2"; }

echo "load before: $(cut -d' ' -f1-3 /proc/loadavg)"
for n in $(seq "$ROUNDS"); do
  for live in 0 1; do run virtual $live "$n"; run real $live "$n"; done
done
echo "load after: $(cut -d' ' -f1-3 /proc/loadavg)"

report() { # MODE LIVE EXPR
  for n in $(seq "$ROUNDS"); do field "$OUT_DIR/$1-$2-$n.json" "$3"; done | median
}
tput0=$(report virtual 0 "d['ticks']/d['wall_s']")
tput1=$(report virtual 1 "d['ticks']/d['wall_s']")
work0=$(report real 0 "d['timing']['work_us']['p99']")
work1=$(report real 1 "d['timing']['work_us']['p99']")
late0=$(report real 0 "d['timing']['lateness_us']['p99']")
late1=$(report real 1 "d['timing']['lateness_us']['p99']")
recv=$(for n in $(seq "$ROUNDS"); do field "$OUT_DIR/virtual-1-$n.client.json" "d['received']"; done | median)
python3 - "$tput0" "$tput1" "$work0" "$work1" "$late0" "$late1" "$recv" <<'EOF'
import json, sys
t0, t1, w0, w1, l0, l1, recv = map(float, sys.argv[1:])
print(json.dumps({
    "virtual_ticks_per_s": {"without_client": round(t0), "with_client": round(t1),
                            "loss_percent": round(100 * (1 - t1 / t0), 1)},
    "virtual_client_messages_received": int(recv),
    "real_time_work_p99_us": {"without_client": w0, "with_client": w1, "growth_us": round(w1 - w0, 3)},
    "real_time_lateness_p99_us": {"without_client": l0, "with_client": l1},
}, indent=2))
EOF
echo "raw outputs: $OUT_DIR"
