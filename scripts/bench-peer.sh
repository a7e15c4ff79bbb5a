#!/usr/bin/env bash
# The DEM step against its peer, in one sitting: LAMMPS (pair gran/hertz/history, the paper's
# contact model) on 1 and 2 MPI ranks, then `shearcell bench step` on 1 and 2 threads, on the
# same settled 4000-grain pack geometry (shared/peers/lammps). Prints medians and ratios.
#
# Usage: scripts/bench-peer.sh [SCRATCH_DIR]   (needs: apt-get install lammps openmpi-bin)
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
scratch="${1:-/tmp/shearcell-peer}"
peer="$root/../shared/peers/lammps"
mkdir -p "$scratch"
if [ ! -f "$scratch/out/settled_serial.restart" ]; then
  cp -r "$peer"/. "$scratch"/ && chmod -R u+w "$scratch" && mkdir -p "$scratch/out"
  (cd "$scratch" && python3 gen_pack.py 12345 pack_init.data \
    && lmp -in in.settle -var nseg 20 -var nrun 20000 -var tag serial -log out/settle.log -screen none)
fi
cargo build --release --manifest-path "$root/Cargo.toml" -q
bin="$root/target/release/shearcell"
cache="$root/target/bench-cache/peer-settled-4000.snap"
"$bin" bench step --steps 100 --segments 1 --cache "$cache" > /dev/null   # settle once, cached

cd "$scratch"
lmp -in in.bench_dense -var nseg 3 -var nrun 20000 -log out/bench1.log -screen none
mpirun --allow-run-as-root --oversubscribe -np 2 lmp -in in.bench_dense -var px 2 -var py 1 \
  -var nseg 3 -var nrun 20000 -log out/bench2.log -screen none
python3 parse_timing.py out/bench1.log out/bench2.log | tee out/lammps.txt

ours1=$("$bin" bench step --threads 1 --steps 5000 --segments 5 --cache "$cache" | tee out/ours1.txt | tail -1 | cut -d= -f2)
ours2=$("$bin" bench step --threads 2 --steps 5000 --segments 5 --cache "$cache" | tee out/ours2.txt | tail -1 | cut -d= -f2)
median() { python3 -c "import re,sys,statistics; v=[float(l.split()[6]) for l in open(sys.argv[1]) if re.match(r'\s+\d+\s+\d+\s+\d+', l)]; print(statistics.median(v))" "$1"; }
python3 - "$ours1" "$ours2" out/bench1.log out/bench2.log <<'PY'
import re, statistics, sys
def lammps(fn):
    t = []
    for l in open(fn):
        m = re.match(r'Loop time of ([\d.eE+-]+) on (\d+) procs for (\d+) steps with (\d+) atoms', l)
        if m:
            t.append(1e9 * float(m[1]) / (int(m[3]) * int(m[4])))
    return statistics.median(t)
o1, o2 = float(sys.argv[1]), float(sys.argv[2])
l1, l2 = lammps(sys.argv[3]), lammps(sys.argv[4])
print("| | 1 core | 2 cores | speed-up on 2 |")
print("|---|---|---|---|")
print(f"| LAMMPS gran/hertz/history, ns per atom-step | {l1:.1f} | {l2:.1f} | {l1 / l2:.2f}× |")
print(f"| shearcell, ns per particle-step | {o1:.1f} | {o2:.1f} | {o1 / o2:.2f}× |")
print(f"| LAMMPS / shearcell | {l1 / o1:.2f}× | {l2 / o2:.2f}× | |")
PY
