#!/usr/bin/env bash
# The serial station against the simulated rig on a pseudo-terminal (kinematic model), two
# measurements, one line each:
#   - sustained ingest with the sample stream at 10× the nominal rate (the controller paced at
#     10× real time: 100 k displacement samples/s in 1000 frames/s), for 300 s of rig time;
#     the link's counters must read zero frames missing, zero CRC errors;
#   - CPU use of the station at the nominal 10 kHz (paced at real time), for 60 s;
# with, for both, the latency from a frame's arrival to its record written and handed to the
# live view (median, p99, max) as the station reports it.
#
# Usage: scripts/bench-serial.sh [SCRATCH_DIR]   (needs /usr/bin/time)
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
scratch="${1:-/tmp/shearcell-bench-serial}"
mkdir -p "$scratch"
cargo build --release --manifest-path "$root/Cargo.toml" -q
bin="$root/target/release/shearcell"
measure() {  # label, pace, shear seconds of rig time
  local label=$1 pace=$2 shear=$3
  sed -e "s/^duration_s = 0.5/duration_s = $shear/" \
      -e "s/^averaging_window_s = \[0.1, 0.5\]/averaging_window_s = [0.1, $shear]/" \
      "$root/tests/data/serial-protocol.toml" > "$scratch/protocol.toml"
  local link="$scratch/rig.link"
  "$bin" simrig --scene "$root/scenes/kinematic-rig.toml" --link "$link" --pace "$pace" \
    2> "$scratch/simrig.err" &
  local simrig=$!
  while [ ! -e "$link" ]; do sleep 0.05; done
  /usr/bin/time -f "%e %U %S" -o "$scratch/time" \
    "$bin" run --rig serial --port "$link" --protocol "$scratch/protocol.toml" \
    --out "$scratch/run.mcap" > /dev/null 2> "$scratch/station.err" || {
      cat "$scratch/station.err"; kill "$simrig"; exit 1; }
  kill -TERM "$simrig"; wait "$simrig" || true
  read -r wall user sys < "$scratch/time"
  local cpu
  cpu=$(python3 -c "print(f'{100 * ($user + $sys) / $wall:.1f}')")
  echo "$label: wall ${wall} s, station CPU ${cpu}% of one core; $(grep '^link:' "$scratch/station.err")"
}
measure "10x nominal rate (100 kHz), 300 s of rig time" 10 300
measure "nominal 10 kHz, 60 s" 1 60
