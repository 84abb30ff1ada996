#!/usr/bin/env bash
# Reruns the insertion learning diagnostics of bench/notes/insertion.md ("Learning"): PPO variants on
# Box2D (LShape2D or Box3D where the name says), each one config in bench/insertion-variants/
# (a committed config with the values its name gives changed, its steps and evaluations as
# recorded: 10 episodes from 𝒯, deterministic); and π_BASE under compliant impedance gains.
# Prints one line per run. ONLY=regex runs the variants whose names match; SEED=S overrides
# the configs' seed, STEPS=N their steps.
# Usage: bench/insertion-variants.sh [ppo|gains|pibase] (default: all three). pibase: π_BASE on
# Box2D with one value changed at a time (friction, the start region, the rotational gain).
set -euo pipefail
# The whole script is one block, read before any of it runs: editing the file during a long
# run cannot change what the run does.
{
cd "$(dirname "$0")/.."
cargo build --release -q -p actuate-cli
A=target/release/actuate
OUT=${OUT:-/tmp/actuate-insertion-variants}
mkdir -p "$OUT"
what=${1:-all}

# Each variant is a config file of its own in bench/insertion-variants/ (NAME.toml, the row
# NAME of bench/notes/insertion.md), frozen as it was run, so changes to the committed configs in
# configs/ leave the rows as they were recorded.
if [[ $what == all || $what == ppo ]]; then
  for cfg in bench/insertion-variants/*.toml; do
    name=$(basename "$cfg" .toml)
    [[ -n ${ONLY:-} && ! $name =~ $ONLY ]] && continue
    rm -rf "$OUT/$name"
    $A train --config "$cfg" ${SEED:+--seed $SEED} ${STEPS:+--steps $STEPS} --out "$OUT/$name" --json > "$OUT/$name.log"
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

if [[ $what == all || $what == pibase ]]; then
  s=$OUT/box2d-pibase.toml
  rate() {  # controller, then the scenario's extra TOML lines
    local c=$1; shift
    printf 'task = "insertion"\nenv = "box2d"\n%b\n' "$*" > "$s"
    $A rollout --task insertion --scenario "$s" --controller "$c" --episodes 100 --seed 0 --json \
      | python3 -c "import json,sys; print(json.load(sys.stdin)['success_rate'])"
  }
  for mu in 0.4 0.2 0.1 0.0; do
    echo "{\"physics.friction\": $mu, \"linear_attractor\": $(rate linear_attractor "[physics]\nfriction = $mu")}"
  done
  for low in 0.10 0.06; do
    for hw in 0.05 0.02 0.01; do
      echo "{\"start.low_m\": $low, \"start.half_width_m\": $hw, \"linear_attractor\": $(rate linear_attractor "[start]\nlow_m = $low\nhalf_width_m = $hw")}"
    done
  done
  for kpr in 16000 64000; do
    gains="[control]\nkp_rotation = $kpr\nkd_rotation = $(python3 -c "import math; print(2 * math.sqrt($kpr))")"
    echo "{\"control.kp_rotation\": $kpr, \"linear_attractor\": $(rate linear_attractor "$gains"), \"scripted\": $(rate scripted "$gains")}"
  done
fi
exit
}
