#!/usr/bin/env bash
# Reruns the insertion learning diagnostics of BENCHMARKS.md ("Learning"): PPO variants on
# Box2D, each a copy of a committed config with the values named changed, trained for
# STEPS (default 50,000) and evaluated every 10k steps (10 episodes from 𝒯, deterministic);
# and π_BASE under compliant impedance gains. Prints one line per run.
# Usage: bench/insertion-variants.sh [ppo|gains] (default: both).
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release -q -p actuate-cli
A=target/release/actuate
OUT=${OUT:-/tmp/actuate-insertion-variants}
mkdir -p "$OUT"
what=${1:-all}

# name | structure | sed expressions applied to configs/insertion-box2d-<structure>-ppo.toml
variants=(
  "residual-logstd-4.6|residual|s/^log_std_init = .*/log_std_init = -4.6/"
  "residual-logstd-6.9|residual|s/^log_std_init = .*/log_std_init = -6.9/"
  "residual-logstd-5.8-lambda0.1|residual|s/^log_std_init = .*/log_std_init = -5.8/;s/^lambda = .*/lambda = 0.1/"
  "residual-logstd-5.8-lambda1|residual|s/^log_std_init = .*/log_std_init = -5.8/"
  "residual-logstd-4.6-lambda0.1|residual|s/^log_std_init = .*/log_std_init = -4.6/;s/^lambda = .*/lambda = 0.1/"
  "residual-head0-perdim-8-2.3-5|residual|s/^log_std_init = .*/log_std_init = [-8.0, -2.3, -5.0]\npolicy_head_gain = 0.0/"
  "residual-head0-perdim-8-3-5|residual|s/^log_std_init = .*/log_std_init = [-8.0, -3.0, -5.0]\npolicy_head_gain = 0.0/"
  "residual-head0|residual|s/^log_std_init = .*/log_std_init = -2.3\npolicy_head_gain = 0.0/"
  "mlp-logstd-4.6|mlp|s/^log_std_init = .*/log_std_init = -4.6/"
  "mlp-logstd-6.9|mlp|s/^log_std_init = .*/log_std_init = -6.9/"
  "msvf-logstd-4.6|msvf|s/^log_std_init = .*/log_std_init = -4.6/"
)

if [[ $what == all || $what == ppo ]]; then
  for v in "${variants[@]}"; do
    IFS='|' read -r name structure edit <<< "$v"
    cfg=$OUT/$name.toml
    sed -e "$edit" -e "s|^scenario = \"insertion-box2d.toml\"|scenario = \"$PWD/configs/insertion-box2d.toml\"|" \
      "configs/insertion-box2d-$structure-ppo.toml" > "$cfg"
    rm -rf "$OUT/$name"
    $A train --config "$cfg" --steps "${STEPS:-50000}" --out "$OUT/$name" --json > "$OUT/$name.log"
    python3 - "$name" "$OUT/$name.log" <<'PY'
import json, sys
name, log = sys.argv[1], sys.argv[2]
evals = []
for line in open(log):
    try:
        d = json.loads(line)
    except ValueError:
        continue
    if 'eval_metrics' in d:
        evals.append((d['step'], d['eval_metrics']['success_rate']['mean'], round(d['mean_return'], 1)))
print(json.dumps({'variant': name, 'step_success_return': evals}))
PY
  done
fi

if [[ $what == all || $what == gains ]]; then
  for kp in 1600 400 100; do
    for kpr in 1600 100 25; do
      s=$OUT/box2d-kp$kp-kpr$kpr.toml
      python3 - "$kp" "$kpr" > "$s" <<'PY'
import math, sys
kp, kpr = float(sys.argv[1]), float(sys.argv[2])
print('task = "insertion"\nenv = "box2d"\n[control]')
print(f'kp_position = {kp}\nkd_position = {2 * math.sqrt(kp)}')      # critically damped
print(f'kp_rotation = {kpr}\nkd_rotation = {2 * math.sqrt(kpr)}')
PY
      for c in linear_attractor scripted; do
        r=$($A rollout --task insertion --scenario "$s" --controller $c --episodes 100 --seed 0 --json)
        echo "{\"kp\": $kp, \"kp_rotation\": $kpr, \"controller\": \"$c\", \"success_rate\": $(python3 -c "import json,sys; print(json.loads(sys.argv[1])['success_rate'])" "$r")}"
      done
    done
  done
fi
