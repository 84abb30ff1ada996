#!/usr/bin/env bash
# Reruns the conveyor learning checks of bench/notes/conveyor-learning.md ("Conveyor tasks,
# 30 minutes of training"; headline rows in BENCHMARKS.md): trains the two configs side by
# side for 30 minutes each (one core each), then evaluates each final checkpoint and its
# task's baseline controller on the same episodes.
# Prints one JSON line per evaluation.
# Usage: bench/conveyor.sh [residual|plain]   (default residual)
#   residual: configs/sorting-residual-ppo.toml, configs/singulation-s3-residual-sac.toml
#   plain:    configs/sorting-ppo.toml,          configs/singulation-s3-sac.toml
# Env: OUT (default /tmp/actuate-bench-conveyor), MINUTES (30), SEED (0),
#      EPISODES_SORTING (10), EPISODES_SINGULATION (20).
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release -q -p actuate-cli
A=target/release/actuate
W=${1:-residual}
OUT=${OUT:-/tmp/actuate-bench-conveyor}
MINUTES=${MINUTES:-30}
SEED=${SEED:-0}
case "$W" in
  residual) SORT=configs/sorting-residual-ppo.toml; SING=configs/singulation-s3-residual-sac.toml ;;
  plain) SORT=configs/sorting-ppo.toml; SING=configs/singulation-s3-sac.toml ;;
  *) echo "usage: $0 [residual|plain]" >&2; exit 2 ;;
esac
STREAM=configs/sorting-stream-6000pph.toml
S09=configs/singulation-s09-paper-code.toml
mkdir -p "$OUT"
train() { # config name
  rm -rf "${OUT:?}/$2"
  $A train --config "$1" --seed "$SEED" --max-minutes "$MINUTES" --out "$OUT/$2" --json > "$OUT/$2.log"
}
train "$SORT" sorting & p1=$!
train "$SING" singulation & p2=$!
wait $p1 $p2
last() { grep '"checkpoint":' "$OUT/$1.log" | tail -1 | python3 -c "import json,sys; print(json.load(sys.stdin)['checkpoint'])"; }
summary() { # label
  python3 -c "import json,sys; d=json.load(sys.stdin); d.pop('gap_histogram', None); d.pop('per_episode', None); d['run']='$1'; print(json.dumps(d))"
}
n=${EPISODES_SORTING:-10}
$A eval --checkpoint "$(last sorting)" --scenario $STREAM --episodes "$n" --seed 0 --json | summary "$W PPO, sorting at 6,000 pph"
$A rollout --task sorting --scenario $STREAM --controller heuristic --episodes "$n" --seed 0 --json | summary "heuristic, sorting at 6,000 pph"
n=${EPISODES_SINGULATION:-20}
$A eval --checkpoint "$(last singulation)" --scenario $S09 --episodes "$n" --seed 0 --json | summary "$W S3-SAC, singulation 9 parcels"
$A rollout --task singulation --scenario $S09 --controller greedy --episodes "$n" --seed 0 --json | summary "greedy, singulation 9 parcels"
