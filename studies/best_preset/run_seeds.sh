#!/bin/bash
# One `brachiate evolve --preset best` run a seed, one at a time (one process, one thread, nice 10), into
# OUT/best-orbitcma-10x-seedS (at 530 generations; else OUT/best-orbitcma-gGENERATIONS-seedS; runs/ is
# ignored by git), each timed by /usr/bin/time into OUT/log.txt, which
# `python -m studies.best_preset --from-runs OUT --run-log OUT/log.txt` reads back.
#
#     studies/best_preset/run_seeds.sh OUT GENERATIONS SEED...
#     studies/best_preset/run_seeds.sh runs/best10 530 30 31 32 33      # ten times the paper's budget
#
# BRACHIATE names the command (default: brachiate on PATH).
set -u
cd "$(dirname "$0")/../.."
out=$1 gens=$2
shift 2
export PYTHONPATH=$PWD/src:$PWD NUMBA_NUM_THREADS=1
brachiate=${BRACHIATE:-brachiate}
mkdir -p "$out"
label=g$gens
[ "$gens" = 530 ] && label=10x
for s in "$@"; do
  d=$out/best-orbitcma-$label-seed$s
  echo "seed $s commit $(git rev-parse HEAD)" >> "$out/log.txt"
  echo "seed $s command brachiate evolve --preset best --seed $s --generations $gens --out $d --quiet --no-report" \
    >> "$out/log.txt"
  echo "seed $s start $(date -u +%FT%TZ) load $(cut -d' ' -f1-3 /proc/loadavg)" >> "$out/log.txt"
  /usr/bin/time -f "seed $s time: wall %e s user %U s sys %S s" -a -o "$out/log.txt" \
    nice -n 10 "$brachiate" evolve --preset best --seed "$s" --generations "$gens" \
      --out "$d" --quiet --no-report > "$out/seed$s.out" 2> "$out/seed$s.err"
  echo "seed $s end $(date -u +%FT%TZ) rc $? load $(cut -d' ' -f1-3 /proc/loadavg)" >> "$out/log.txt"
done
