#!/usr/bin/env bash
# Side-by-side simulator timing of two `actuate` binaries (bench/notes/simulators.md,
# "Simulator throughput"): alternates them ROUNDS times on the crowded kinematic-sorting
# command and prints each run's env steps/s and reward_sum (the trajectories' fingerprint: a
# change meant only to be faster must leave it unchanged), then the median and best per binary. On a
# machine whose speed drifts between minutes, only alternation compares two builds.
#
#   bench/sim-ab.sh OLD_BINARY NEW_BINARY [ROUNDS=4] [STEPS=2000000]
set -euo pipefail
a=${1:?old binary}; b=${2:?new binary}; rounds=${3:-4}; steps=${4:-2000000}
for _ in $(seq "$rounds"); do
  for bin in "$a" "$b"; do
    "$bin" bench sim --task sorting --parcels 20 --steps "$steps" --json |
      python3 -c "import json, sys; d = json.load(sys.stdin); print('$bin', round(d['env_steps_per_s']), d.get('reward_sum'))"
  done
done | python3 -c "
import statistics, sys
runs = {}
for line in sys.stdin:
    print(line.strip())
    name, rate, _ = line.split()
    runs.setdefault(name, []).append(int(rate))
for name, rates in runs.items():
    print(name, 'median', statistics.median(rates), 'best', max(rates))
"
