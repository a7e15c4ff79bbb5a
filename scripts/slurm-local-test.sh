#!/usr/bin/env bash
# A campaign on a real Slurm: install Debian's slurm-wlm and munge (if missing), start a
# single-node cluster on localhost (munged, slurmctld, slurmd; state in a scratch folder),
# submit the campaign's job arrays with the scripts `shearcell campaign --slurm` writes, wait
# for them, and check that every run's result equals a local run's; then a failed training
# (the other trajectory's measurements still run), and a training cancelled mid-run and
# resubmitted (it resumes from its checkpoint). Stops the daemons it started on the way out.
#
# Usage: [SHEARCELL_BIN=...] scripts/slurm-local-test.sh [CAMPAIGN.toml] [SCRATCH_DIR]
#   (default: tests/data/campaign-small/campaign.toml, 4 runs of a few seconds; run as root or
#   with sudo, which the daemons need)
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
campaign="${1:-$root/tests/data/campaign-small/campaign.toml}"
scratch="${2:-/tmp/shearcell-slurm}"
sudo=""; [ "$(id -u)" = 0 ] || sudo=sudo
if ! command -v slurmctld > /dev/null || ! command -v munged > /dev/null || ! command -v pgrep > /dev/null; then
  echo "== apt-get install slurm-wlm munge procps"
  $sudo apt-get update -qq
  $sudo env DEBIAN_FRONTEND=noninteractive apt-get install -y -qq slurm-wlm munge procps > /dev/null
fi
# SHEARCELL_BIN: a binary already built (CI passes the test build's); default: a release build.
bin="${SHEARCELL_BIN:-}"
if [ -z "$bin" ]; then
  cargo build --release --manifest-path "$root/Cargo.toml" -q
  bin="$root/target/release/shearcell"
fi
rm -rf "$scratch"; mkdir -p "$scratch"/{state,spool,log}
conf="$scratch/slurm.conf"
# The node is this host on the loopback address, so that a machine whose name does not resolve
# (a fresh container or chroot, without its name in /etc/hosts) still reaches its own daemons.
host=$(hostname -s)
cpus=$(nproc)
cat > "$conf" <<CONF
ClusterName=shearcell-test
SlurmctldHost=$host(127.0.0.1)
SlurmUser=$(id -un)
AuthType=auth/munge
StateSaveLocation=$scratch/state
SlurmdSpoolDir=$scratch/spool
SlurmctldPidFile=$scratch/slurmctld.pid
SlurmdPidFile=$scratch/slurmd.pid
SlurmctldLogFile=$scratch/log/slurmctld.log
SlurmdLogFile=$scratch/log/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
ReturnToService=2
MpiDefault=none
JobAcctGatherType=jobacct_gather/none
NodeName=$host NodeAddr=127.0.0.1 CPUs=$cpus RealMemory=$(awk '/^MemTotal/ { print int($2 / 1024) }' /proc/meminfo) State=UNKNOWN
PartitionName=test Nodes=$host Default=YES MaxTime=INFINITE State=UP
CONF
export SLURM_CONF="$conf"
started=()
cleanup() {
  for pid in "${started[@]}"; do $sudo kill "$pid" 2> /dev/null || true; done
  # slurmctld saves its state on the way out: wait (up to 15 s) until every daemon is gone.
  for _ in $(seq 30); do
    alive=0
    for pid in "${started[@]}"; do kill -0 "$pid" 2> /dev/null && alive=1; done
    [ "$alive" = 0 ] && break
    sleep 0.5
  done
}
trap cleanup EXIT
if ! pgrep -x munged > /dev/null; then
  [ -f /etc/munge/munge.key ] || $sudo mungekey --create > /dev/null
  $sudo mkdir -p /run/munge && $sudo chown munge: /run/munge 2> /dev/null || true
  # munged runs as its own user; as root that is runuser's job (sudo may not be installed).
  if [ -z "$sudo" ]; then
    runuser -u munge -- munged 2> /dev/null || munged --force
  else
    sudo -u munge munged 2> /dev/null || sudo munged --force
  fi
  started+=("$(pgrep -xn munged)")
fi
$sudo env SLURM_CONF="$conf" slurmctld
$sudo env SLURM_CONF="$conf" slurmd
sleep 1
started+=("$(cat "$scratch/slurmctld.pid")" "$(cat "$scratch/slurmd.pid")")
for _ in $(seq 60); do
  # Until slurmctld answers, sinfo fails: under `set -e -o pipefail` that must not end the script.
  state=$(sinfo -h -N -o %T 2> /dev/null | head -1 || true)
  [ "$state" = idle ] && break
  sleep 1
done
echo "== single-node Slurm on $host: node $state ($(sinfo --version))"
[ "$state" = idle ] || { cat "$scratch/log/slurmctld.log" "$scratch/log/slurmd.log"; exit 1; }

# Wait (up to 15 minutes) until the queue is empty.
wait_for_queue() {
  for _ in $(seq 4500); do
    [ -z "$(squeue -h -o %i)" ] && return 0
    sleep 0.2
  done
  echo "jobs still queued after 15 minutes"; squeue; exit 1
}

echo "== local run"
"$bin" campaign "$campaign" --out "$scratch/local" --quiet > /dev/null
echo "== the same campaign as Slurm job arrays, --time and --mem from its measured cost"
"$bin" bench campaign "$campaign" --shear-fraction 0.1 --out "$scratch/cost.toml" > /dev/null 2>&1
"$bin" campaign "$campaign" --out "$scratch/cluster" --slurm --cost "$scratch/cost.toml"
grep -q '^#SBATCH --time=' "$scratch/cluster/slurm/train.sbatch" && grep -q '^#SBATCH --mem=' "$scratch/cluster/slurm/measure.sbatch" || {
  echo "no --time/--mem from the cost file"; cat "$scratch/cluster/slurm/train.sbatch"; exit 1
}
bash "$scratch/cluster/slurm/submit.sh"
wait_for_queue
# No accounting storage is configured (sacct would answer nothing): the manifest below, which
# the collect job writes, is what says every task finished.
echo "== jobs done ($(ls "$scratch/cluster/slurm/logs" | wc -l) job logs)"
python3 - "$scratch/local/manifest.json" "$scratch/cluster/manifest.json" <<'PY'
import json, sys
def results(path):
    m = json.load(open(path))
    out = {}
    for kind in ("trajectories", "measurements"):
        for t in m[kind]:
            s = dict(t["summary"])
            s.pop("wall_time_s", None)
            out[t["id"]] = json.dumps(s, sort_keys=True)
    return out
for path in sys.argv[1:]:
    m = json.load(open(path))
    unfinished = [t["id"] for kind in ("trajectories", "measurements") for t in m[kind] if t["summary"] is None]
    assert not unfinished, f"{path}: not finished: {unfinished}"
local, cluster = results(sys.argv[1]), results(sys.argv[2])
assert local.keys() == cluster.keys(), (sorted(local), sorted(cluster))
diff = [k for k in local if local[k] != cluster[k]]
assert not diff, f"results differ: {diff}"
print(f"== {len(local)} tasks run as Slurm job arrays: every result equals the local run's")
PY

echo "== one training fails: the other trajectory's measurements still run"
# The first trajectory's training log cannot be created (a folder is in its way), so its task
# fails; its measurements are cancelled, not left pending, and the second trajectory's run.
broken="$scratch/broken"
"$bin" campaign "$campaign" --out "$broken" --slurm > /dev/null
first=$(ls "$scratch/local/training" | grep '\.mcap$' | sort | head -1)
first="${first%.mcap}"
mkdir -p "$broken/training/$first.mcap.partial/blocked"
bash "$broken/slurm/submit.sh"
wait_for_queue
healthy=$(ls "$scratch/local/runs" | grep '\.mcap$' | grep -vc "^$first-" || true)
ran=$(ls "$broken/runs" 2> /dev/null | grep '\.mcap$' | grep -vc "^$first-" || true)
blocked=$(ls "$broken/runs" 2> /dev/null | grep -c "^$first-" || true)
[ "$ran" = "$healthy" ] && [ "$blocked" = 0 ] || {
  echo "expected the $healthy measurements of the healthy training and none of $first; got $ran and $blocked"
  tail -n 20 "$scratch"/log/*.log; exit 1
}
echo "== $first failed; the other trajectory's $ran measurements ran, $first's none"

echo "== a training killed mid-run resumes from its checkpoint when resubmitted"
# One trajectory of 2 training cycles (n = 1, 3: snapshots after the preparation and after
# cycle 2). A named pipe where the snapshot after cycle 2 goes holds the task there (its write
# waits for a reader), after its checkpoint of cycle 1: it is cancelled, as a time limit kills
# a task, and its measurements with it. Resubmitted, it continues from cycle 1, and the results
# equal a local uninterrupted run's.
resume="$scratch/resume"
mkdir -p "$resume"
cat > "$resume/campaign.toml" <<TOML
name = "resume"
scene = "$root/tests/data/dem-rig-small.toml"
protocol = "$root/tests/data/short-protocol.toml"
realizations = 1
[axes]
n = [1, 3]
TOML
"$bin" campaign "$resume/campaign.toml" --out "$resume/local" --quiet > /dev/null
"$bin" campaign "$resume/campaign.toml" --out "$resume/cluster" --slurm > /dev/null 2>&1
mkfifo "$resume/cluster/snapshots/r000-c02.snap.partial"
bash "$resume/cluster/slurm/submit.sh" > /dev/null
# The checkpoint's cycle count is the first field after its 7-byte tag and version byte: a
# postcard varint (7 bits a byte, low first; sim/src/stored.rs).
checkpoint_cycles() {
  python3 -c '
import sys
b = open(sys.argv[1], "rb").read()[8:]
v = 0
for i, x in enumerate(b[:5]):
    v |= (x & 0x7F) << (7 * i)
    if x < 0x80:
        break
print(v)' "$1" 2> /dev/null || echo -1
}
for _ in $(seq 300); do
  [ "$(checkpoint_cycles "$resume/cluster/training/r000.checkpoint")" = 1 ] && break
  sleep 0.1
done
[ "$(checkpoint_cycles "$resume/cluster/training/r000.checkpoint")" = 1 ] || {
  echo "no checkpoint after cycle 1"; cat "$resume/cluster/slurm/logs/"*; exit 1
}
# Everything of it: the training, its measurements and the collect job (which, run, would take up
# the unfinished training itself).
scancel $(squeue -h -o %i)
wait_for_queue
[ ! -e "$resume/cluster/training/r000.mcap" ] && [ -z "$(ls "$resume/cluster/runs" | grep '\.mcap$' || true)" ] || {
  echo "the cancelled training or its measurements finished"; exit 1
}
rm "$resume/cluster/snapshots/r000-c02.snap.partial"
bash "$resume/cluster/slurm/submit.sh" > /dev/null
wait_for_queue
grep -h "resumed from its checkpoint after 1 cycles" "$resume/cluster/slurm/logs/"shearcell-train-* || {
  echo "the resubmitted training did not resume"; cat "$resume/cluster/slurm/logs/"*; exit 1
}
python3 - "$resume/local/manifest.json" "$resume/cluster/manifest.json" <<'PY'
import json, sys
def results(path):
    m = json.load(open(path))
    return {t["id"]: json.dumps({k: v for k, v in t["summary"].items() if k != "wall_time_s"}, sort_keys=True)
            for kind in ("trajectories", "measurements") for t in m[kind]}
for path in sys.argv[1:]:
    m = json.load(open(path))
    unfinished = [t["id"] for kind in ("trajectories", "measurements") for t in m[kind] if t["summary"] is None]
    assert not unfinished, f"{path}: not finished: {unfinished}"
local, cluster = results(sys.argv[1]), results(sys.argv[2])
assert local == cluster, (local, cluster)
print(f"== the cancelled training resumed after cycle 1; its {len(local) - 1} measurements ran; every result equals the local run's")
PY
cmp "$resume/local/snapshots/r000-c02.snap" "$resume/cluster/snapshots/r000-c02.snap"
