#!/usr/bin/env bash
# Rigid singulation (12 parcels): speed and the deepest parcel–parcel overlap of random
# rollouts under other rapier settings. The substeps and solver iterations are config keys;
# the rest come from the environment of a binary built with
# bench/experiments/rigid-rapier-settings-env.patch (git apply it, build, copy the binary
# aside, pass it as BIN). With the committed binary only the first, second and fifth rows
# below mean what they say.
#
#   BIN=/tmp/actuate-rapier-env bench/rigid-settings.sh
set -euo pipefail
cd "$(dirname "$0")/.."
BIN=${BIN:-target/release/actuate}
STEPS=${STEPS:-50000}
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
row() { # substeps solver_iterations [VAR=value ...]
  local sub=$1 it=$2
  shift 2
  sed "s/^substeps = 3 /substeps = $sub /; s/^solver_iterations = 1 /solver_iterations = $it /" \
    configs/singulation-s12-rigid.toml > "$tmp/s.toml"
  local speed overlaps=""
  speed=$(env "$@" "$BIN" bench sim --task singulation --scenario "$tmp/s.toml" --parcels 12 \
    --steps "$STEPS" --json | python3 -c 'import json,sys; d=json.load(sys.stdin); print(round(d["env_steps_per_s"]), d["reward_sum"])')
  for seed in 4 5; do
    env "$@" "$BIN" rollout --task singulation --scenario "$tmp/s.toml" --controller random \
      --episodes 1 --seed "$seed" --trace "$tmp/t.jsonl" --json > /dev/null
    overlaps+=" $(python3 bench/rigid-overlap.py "$tmp/t.jsonl" | python3 -c 'import json,sys; print(json.load(sys.stdin)["deepest_overlap_mm"])')"
  done
  echo "substeps=$sub solver_iterations=$it $* | env steps/s, reward_sum: $speed | deepest overlap (mm), seeds 4 and 5:$overlaps"
}
row 3 1
row 2 2
row 3 1 MAXCCD=0
row 3 1 STAB=0
row 1 3
row 2 1 MAXCCD=0
row 2 1 MAXCCD=0 PGS=2
