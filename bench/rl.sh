#!/usr/bin/env bash
# Reruns the RL numbers of BENCHMARKS.md (details: bench/notes/learning.md): Pendulum
# learning checks (3 seeds each) with the final deterministic evaluation, and training
# throughput. Prints one JSON line per run.
# Usage: bench/rl.sh [ppo|sac|all]   (default all)
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release -q -p actuate-cli
A=target/release/actuate
W=${1:-all}
OUT=${OUT:-/tmp/actuate-bench-rl}
run() { # config seed
  local name; name=$(basename "$1" .toml)
  local dir="$OUT/$name-seed$2"
  rm -rf "$dir"
  local last
  last=$($A train --config "$1" --seed "$2" --out "$dir" --json | grep eval_mean_return | tail -1)
  echo "$last" | python3 -c "import json,sys; d=json.load(sys.stdin); print(json.dumps({'config': '$1', 'seed': $2, 'step': d['step'], 'eval_mean_return': d['eval_mean_return'], 'train_mean_return': d['mean_return'], 'steps_per_s': d['steps_per_s']}))"
}
if [ "$W" = all ] || [ "$W" = ppo ]; then
  for s in 0 1 2; do run configs/pendulum-ppo.toml $s; done
  for s in 0 1 2; do run configs/pendulum-ppo-zoo.toml $s; done
fi
if [ "$W" = all ] || [ "$W" = sac ]; then
  for s in 0 1 2; do run configs/pendulum-sac.toml $s; done
fi
