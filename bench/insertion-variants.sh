#!/usr/bin/env bash
# Reruns the insertion learning diagnostics of BENCHMARKS.md ("Learning"): PPO variants on
# Box2D (LShape2D where the name says), each a copy of a committed config with the values
# named changed, trained for STEPS (default 50,000; a variant may name its own) and evaluated
# every 10k steps (10 episodes from 𝒯, deterministic); and π_BASE under compliant impedance
# gains. Prints one line per run. ONLY=regex runs the variants whose names match; SEED=S
# overrides the configs' seed.
# Usage: bench/insertion-variants.sh [ppo|gains|pibase] (default: all three). pibase: π_BASE on
# Box2D with one value changed at a time (friction, the start region, the rotational gain).
set -euo pipefail
# The whole script is one block, read before any of it runs: editing the file during a long
# run (adding a variant row) cannot change what the run does.
{
cd "$(dirname "$0")/.."
cargo build --release -q -p actuate-cli
A=target/release/actuate
OUT=${OUT:-/tmp/actuate-insertion-variants}
mkdir -p "$OUT"
what=${1:-all}

# The committed residual config is tuned (lr 3e-5, head 0, per-dimension σ); the variants
# below start from the shared setting of the mlp and msvf configs, so they restore it first.
SHARED='s/^learning_rate = .*/learning_rate = 3e-4/;/^policy_head_gain/d;/^# ours, per action/,/^log_std_init/c\
log_std_init = -2.3'
# Likewise the mlp configs (state-dependent σ, lr 1e-4, evaluations every 50k since
# 2026-12-18): the mlp variants start from the setting they were run from.
MLP_SHARED='s/^learning_rate = .*/learning_rate = 3e-4/;/^state_dependent_std/d;s/^every_steps = .*/every_steps = 10_000/;s/^checkpoint_every_steps = .*/checkpoint_every_steps = 50_000/'
# And the Box2D msvf config (lr 1e-4, state-dependent σ, correlated noise, initial_scale 10
# since 2026-12-18): its variants start from the shared setting too.
MSVF_SHARED='s/^total_steps = .*/total_steps = 100_000/;s/^checkpoint_every_steps = .*/checkpoint_every_steps = 50_000/;s/^learning_rate = .*/learning_rate = 3e-4/;/^state_dependent_std/d;/^noise_correlation/d;/^initial_scale/d;/^# ours, per action/,/^log_std_init/c\
log_std_init = -2.3'
# And the LShape2D residual config (state-dependent σ, correlated noise, 5 epochs, 1 M steps,
# evaluations every 50k since 2026-12-18).
LSHAPE_RESIDUAL_SHARED='s/^total_steps = .*/total_steps = 100_000/;s/^learning_rate = .*/learning_rate = 3e-4/;/^state_dependent_std/d;/^noise_correlation/d;s/^n_epochs = .*/n_epochs = 10/;s/^every_steps = .*/every_steps = 10_000/'
TUNED='s/^log_std_init = .*/log_std_init = [-8.0, -2.3, -5.0]\npolicy_head_gain = 0.0/'
SD='state_dependent_std = true'

# name | structure | sed expressions applied to configs/insertion-<env>-<structure>-ppo.toml
# | env (default box2d) | steps (default STEPS)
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
  "residual-tuned-lr1e-5|residual|$TUNED;s/^learning_rate = .*/learning_rate = 1e-5/||50000"
  "residual-tuned-lr3e-5|residual|$TUNED;s/^learning_rate = .*/learning_rate = 3e-5/||100000"
  "residual-tuned-lr1e-4|residual|$TUNED;s/^learning_rate = .*/learning_rate = 1e-4/||100000"
  "residual-statestd-lr3e-4|residual|s/^log_std_init = .*/log_std_init = -2.3\npolicy_head_gain = 0.0\n$SD/||100000"
  "residual-tuned-statestd-lr1e-4|residual|$TUNED;s/^learning_rate = .*/learning_rate = 1e-4\n$SD/||100000"
  "mlp-lr3e-5|mlp|s/^learning_rate = .*/learning_rate = 3e-5/||100000"
  "mlp-perdim-lr3e-5|mlp|s/^log_std_init = .*/log_std_init = [-8.0, -2.3, -5.0]/;s/^learning_rate = .*/learning_rate = 3e-5/||100000"
  "mlp-statestd-lr1e-4|mlp|s/^log_std_init = .*/log_std_init = -2.3\n$SD/;s/^learning_rate = .*/learning_rate = 1e-4/||200000"
  "msvf-perdim-lr3e-5|msvf|s/^log_std_init = .*/log_std_init = [-8.0, -2.3, -5.0]/;s/^learning_rate = .*/learning_rate = 3e-5/||300000"
  "msvf-scale10-perdim-lr3e-5|msvf|s/^log_std_init = .*/log_std_init = [-8.0, -2.3, -5.0]/;s/^learning_rate = .*/learning_rate = 3e-5/;s/^kind = \"msvf\".*/kind = \"msvf\"\ninitial_scale = 10.0/;s/^checkpoint_every_steps = .*/checkpoint_every_steps = 10_000/||150000"
  "msvf-scale10-perdim-lr1e-4|msvf|s/^log_std_init = .*/log_std_init = [-8.0, -2.3, -5.0]/;s/^learning_rate = .*/learning_rate = 1e-4/;s/^kind = \"msvf\".*/kind = \"msvf\"\ninitial_scale = 10.0/;s/^checkpoint_every_steps = .*/checkpoint_every_steps = 10_000/||60000"
  "msvf-scale10-perdim-lr6e-5|msvf|s/^log_std_init = .*/log_std_init = [-8.0, -2.3, -5.0]/;s/^learning_rate = .*/learning_rate = 6e-5/;s/^kind = \"msvf\".*/kind = \"msvf\"\ninitial_scale = 10.0/;s/^checkpoint_every_steps = .*/checkpoint_every_steps = 10_000/||60000"
  "msvf-scale10-perdim-mirror-lr1e-4|msvf|s/^log_std_init = .*/log_std_init = [-8.0, -2.3, -5.0]/;s/^learning_rate = .*/learning_rate = 1e-4\nmirror_augment = true/;s/^kind = \"msvf\".*/kind = \"msvf\"\ninitial_scale = 10.0/;s/^checkpoint_every_steps = .*/checkpoint_every_steps = 10_000/||60000"
  "msvf-scale10-perdim-mirror-lr3e-5|msvf|s/^log_std_init = .*/log_std_init = [-8.0, -2.3, -5.0]/;s/^learning_rate = .*/learning_rate = 3e-5\nmirror_augment = true/;s/^kind = \"msvf\".*/kind = \"msvf\"\ninitial_scale = 10.0/;s/^checkpoint_every_steps = .*/checkpoint_every_steps = 10_000/||60000"
  "msvf-scale10-perdim-statestd-lr1e-4|msvf|s/^log_std_init = .*/log_std_init = [-8.0, -2.3, -5.0]/;s/^learning_rate = .*/learning_rate = 1e-4\n$SD/;s/^kind = \"msvf\".*/kind = \"msvf\"\ninitial_scale = 10.0/;s/^checkpoint_every_steps = .*/checkpoint_every_steps = 10_000/||60000"
  "msvf-scale10-perdim-statestd-mirror-lr1e-4|msvf|s/^log_std_init = .*/log_std_init = [-8.0, -2.3, -5.0]/;s/^learning_rate = .*/learning_rate = 1e-4\n$SD\nmirror_augment = true/;s/^kind = \"msvf\".*/kind = \"msvf\"\ninitial_scale = 10.0/;s/^checkpoint_every_steps = .*/checkpoint_every_steps = 10_000/||60000"
  "msvf-scale10-perdim-statestd-rho0.9-lr1e-4|msvf|s/^log_std_init = .*/log_std_init = [-8.0, -2.3, -5.0]/;s/^learning_rate = .*/learning_rate = 1e-4\n$SD\nnoise_correlation = 0.9/;s/^kind = \"msvf\".*/kind = \"msvf\"\ninitial_scale = 10.0/;s/^checkpoint_every_steps = .*/checkpoint_every_steps = 10_000/||60000"
  "box3d-residual-tuned-lr3e-5|residual|s/^log_std_init = .*/log_std_init = [-8.0, -8.0, -2.3, -5.0, -5.0, -5.0]\npolicy_head_gain = 0.0/;s/^learning_rate = .*/learning_rate = 3e-5/|box3d|150000"
  "lshape2d-residual-tuned-lr3e-5|residual|$TUNED;s/^learning_rate = .*/learning_rate = 3e-5/|lshape2d|150000"
  "lshape2d-residual-x4.6-statestd-lr1e-4|residual|s/^log_std_init = .*/log_std_init = [-4.6, -2.3, -5.0]\npolicy_head_gain = 0.0\n$SD/;s/^learning_rate = .*/learning_rate = 1e-4/|lshape2d|150000"
  "lshape2d-residual-statestd-lr1e-4-long|residual|s/^learning_rate = .*/learning_rate = 1e-4\n$SD/;s/^every_steps = .*/every_steps = 50_000/|lshape2d|1000000"
  "lshape2d-residual-statestd-lr1e-4-ent5e-3-long|residual|s/^learning_rate = .*/learning_rate = 1e-4\n$SD\nent_coef = 0.005/;s/^every_steps = .*/every_steps = 50_000/|lshape2d|1000000"
  "lshape2d-residual-statestd-lr1e-4-rho0.9-long|residual|s/^learning_rate = .*/learning_rate = 1e-4\n$SD\nnoise_correlation = 0.9/;s/^every_steps = .*/every_steps = 50_000/|lshape2d|1000000"
  "lshape2d-residual-statestd-lr1e-4-rho0.97-long|residual|s/^learning_rate = .*/learning_rate = 1e-4\n$SD\nnoise_correlation = 0.97/;s/^every_steps = .*/every_steps = 50_000/|lshape2d|1000000"
  "lshape2d-residual-statestd-lr1e-4-rho0.9-epochs5-long|residual|s/^learning_rate = .*/learning_rate = 1e-4\n$SD\nnoise_correlation = 0.9/;s/^n_epochs = .*/n_epochs = 5/;s/^every_steps = .*/every_steps = 50_000/|lshape2d|1000000"
  "lshape2d-residual-statestd-lr1e-4-rho0.9-clip0.1-long|residual|s/^learning_rate = .*/learning_rate = 1e-4\n$SD\nnoise_correlation = 0.9/;s/^clip_range = .*/clip_range = 0.1/;s/^every_steps = .*/every_steps = 50_000/|lshape2d|1000000"
  "lshape2d-residual-statestd-lr1e-4-rho0.9-kl0.02-long|residual|s/^learning_rate = .*/learning_rate = 1e-4\n$SD\nnoise_correlation = 0.9\ntarget_kl = 0.02/;s/^every_steps = .*/every_steps = 50_000/|lshape2d|1500000"
  "lshape2d-residual-statestd-lr1e-4-rho0.9-decay-long|residual|s/^learning_rate = .*/learning_rate = 1e-4\n$SD\nnoise_correlation = 0.9\nlinear_lr_decay = true/;s/^every_steps = .*/every_steps = 50_000/|lshape2d|1500000"
  "lshape2d-msvf-scale10-statestd-lr1e-4-long|msvf|s/^learning_rate = .*/learning_rate = 1e-4\n$SD/;s/^kind = \"msvf\".*/kind = \"msvf\"\ninitial_scale = 10.0/;s/^every_steps = .*/every_steps = 50_000/;s/^checkpoint_every_steps = .*/checkpoint_every_steps = 100_000/|lshape2d|1000000"
  "box3d-msvf-box2d-recipe|msvf|s/^log_std_init = .*/log_std_init = [-8.0, -8.0, -2.3, -5.0, -5.0, -5.0]/;s/^learning_rate = .*/learning_rate = 1e-4\n$SD\nnoise_correlation = 0.9/;s/^kind = \"msvf\".*/kind = \"msvf\"\ninitial_scale = 10.0/;s/^checkpoint_every_steps = .*/checkpoint_every_steps = 10_000/|box3d|60000"
  "lshape2d-msvf-box2d-recipe|msvf|s/^log_std_init = .*/log_std_init = [-8.0, -2.3, -5.0]/;s/^learning_rate = .*/learning_rate = 1e-4\n$SD\nnoise_correlation = 0.9/;s/^kind = \"msvf\".*/kind = \"msvf\"\ninitial_scale = 10.0/;s/^every_steps = .*/every_steps = 25_000/|lshape2d|300000"
  "lshape2d-residual-x4.6-lr3e-5|residual|s/^log_std_init = .*/log_std_init = [-4.6, -2.3, -5.0]\npolicy_head_gain = 0.0/;s/^learning_rate = .*/learning_rate = 3e-5/|lshape2d|150000"
)

if [[ $what == all || $what == ppo ]]; then
  for v in "${variants[@]}"; do
    IFS='|' read -r name structure edit env steps <<< "$v"
    [[ -n ${ONLY:-} && ! $name =~ $ONLY ]] && continue
    env=${env:-box2d}
    cfg=$OUT/$name.toml
    base=configs/insertion-$env-$structure-ppo.toml
    case $structure in
      residual) [[ $env == lshape2d ]] && shared=$LSHAPE_RESIDUAL_SHARED || shared=$SHARED ;;
      mlp) shared=$MLP_SHARED ;;
      msvf) [[ $env == box2d ]] && shared=$MSVF_SHARED || shared= ;;
      *) shared= ;;
    esac
    sed -e "$shared" "$base" | sed -e "$edit" \
      -e "s|^scenario = \"insertion-$env.toml\"|scenario = \"$PWD/configs/insertion-$env.toml\"|" > "$cfg"
    rm -rf "$OUT/$name"
    $A train --config "$cfg" ${SEED:+--seed $SEED} --steps "${steps:-${STEPS:-50000}}" --out "$OUT/$name" --json > "$OUT/$name.log"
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
