#!/usr/bin/env bash
# Reruns the insertion learning numbers of bench/notes/insertion.md: PPO with each policy structure on
# each simulated insertion env, the curve of in-training evaluations (10 episodes from 𝒯,
# deterministic policy, every 10k steps) and a final evaluation from 𝒯 and from 𝒢.
# Prints one JSON line per run. Usage: bench/insertion.sh [ENV ...] (default box2d lshape2d)
# with STRUCTURES="mlp residual msvf", SEEDS="0", STEPS (default: the config's).
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release -q -p actuate-cli
A=target/release/actuate
OUT=${OUT:-/tmp/actuate-bench-insertion}
ENVS=${*:-box2d lshape2d}
for env in $ENVS; do
  for s in ${STRUCTURES:-mlp residual msvf}; do
    for seed in ${SEEDS:-0}; do
      cfg=configs/insertion-$env-$s-ppo.toml
      dir=$OUT/$env-$s-seed$seed
      rm -rf "$dir"; mkdir -p "$OUT"
      $A train --config "$cfg" --seed "$seed" --out "$dir" --json ${STEPS:+--steps $STEPS} > "$dir.log"
      ckpt=$(ls -d "$dir"/step-* | sort | tail -1)
      t=$($A eval --checkpoint "$ckpt" --episodes 100 --seed 7 --json)
      g=$($A eval --checkpoint "$ckpt" --episodes 100 --seed 7 --region G --json)
      python3 - "$cfg" "$seed" "$dir.log" "$t" "$g" <<'PY'
import json, sys
cfg, seed, log, t, g = sys.argv[1], int(sys.argv[2]), sys.argv[3], json.loads(sys.argv[4]), json.loads(sys.argv[5])
curve, speed = [], None
for line in open(log):
    try:
        d = json.loads(line)
    except ValueError:
        continue
    speed = d.get('steps_per_s', speed)
    if 'eval_metrics' in d:
        curve.append([d['step'], d['eval_metrics']['success_rate']['mean'], d['eval_metrics']['steps_to_goal']['mean']])
first = next((s for s, r, _ in curve if r >= 1.0), None)
m = lambda r, k: round(r['metrics'][k]['mean'], 3)
print(json.dumps({'config': cfg, 'seed': seed, 'steps_per_s': round(speed or 0), 'first_step_at_success_1': first,
                  'T_success': m(t, 'success_rate'), 'T_steps_to_goal': m(t, 'steps_to_goal'),
                  'G_success': m(g, 'success_rate'), 'G_steps_to_goal': m(g, 'steps_to_goal'),
                  'curve_step_success_steps': curve}))
PY
    done
  done
done
