#!/usr/bin/env bash
# The analysis of a one-hour 10 kHz recording (36 M displacement samples), streamed: wall time and
# peak memory of `shearcell analyze`, beside the time the python `mcap` package takes only to read
# and decode the same file. Prints one line per measurement.
#
# Usage: scripts/bench-analysis.sh [SCRATCH_DIR]   (needs python3 with mcap, /usr/bin/time)
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
scratch="${1:-/tmp/shearcell-bench-analysis}"
mkdir -p "$scratch"
cargo build --release --manifest-path "$root/Cargo.toml" -q
bin="$root/target/release/shearcell"
log="$scratch/one-hour.mcap"
if [ ! -f "$log" ]; then
  "$bin" run --rig sim --scene "$root/scenes/kinematic-rig.toml" \
    --protocol "$root/scripts/one-hour-protocol.toml" --out "$log" > /dev/null
fi
echo "recording: $(du -m "$log" | cut -f1) MB"
measure() {  # label, command...
  local label=$1; shift
  /usr/bin/time -f "%e %M" -o "$scratch/time" "$@" > /dev/null 2> "$scratch/stderr" || {
    cat "$scratch/stderr"; exit 1; }
  read -r wall kb < "$scratch/time"
  echo "$label: wall ${wall} s, peak memory $((kb / 1024)) MB"
}
measure "shearcell analyze" "$bin" analyze "$log" --out "$scratch/report"
measure "python mcap, read and decode every message" python3 -c '
import json, sys
from mcap.reader import make_reader
n = 0
with open(sys.argv[1], "rb") as f:
    for schema, channel, message in make_reader(f).iter_messages():
        json.loads(message.data); n += 1
print(n)' "$log"
measure "python mcap, read only" python3 -c '
import sys
from mcap.reader import make_reader
n = 0
with open(sys.argv[1], "rb") as f:
    for _ in make_reader(f).iter_messages():
        n += 1
print(n)' "$log"
