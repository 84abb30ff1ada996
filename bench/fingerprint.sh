#!/usr/bin/env bash
# The trajectories' fingerprint of an `actuate` binary: what a change meant to keep results
# must leave unchanged. For every task and fidelity `bench sim`'s reward_sum, every
# controller's rollout metrics, and for every training config of configs/ a short run's
# checkpoint (the sha256 of its tensors, the manifest without its wall time and code version)
# and an evaluation of it. Two binaries' outputs are compared with `diff -r`:
#
#   bench/fingerprint.sh OLD_BINARY /tmp/fp-old
#   bench/fingerprint.sh NEW_BINARY /tmp/fp-new
#   diff -r /tmp/fp-old/summary /tmp/fp-new/summary && echo same
#
# STEPS (default 4096) is each training run's length; ONLY and SKIP (regexes) pick configs
# (SKIP=msvf-sac leaves out the one that takes most of the time).
set -euo pipefail
bin=$(realpath "${1:?actuate binary}"); out=${2:?output directory}
steps=${STEPS:-4096}; only=${ONLY:-.}; skip=${SKIP:-^$}
cd "$(dirname "$0")/.."
mkdir -p "$out/summary" "$out/runs"
sim() { # name, args...
  local name=$1; shift
  "$bin" bench sim "$@" --json | python3 -c "import json, sys; d = json.load(sys.stdin); print(d['reward_sum'])" \
    > "$out/summary/sim-$name.txt"
}
sim sorting-kinematic --task sorting --parcels 20 --steps 20000
sim sorting-forward --task sorting --parcels 20 --steps 20000 --actions forward
sim sorting-stream --task sorting --scenario configs/sorting-stream-6000pph.toml --steps 20000
sim sorting-dynamic --task sorting --scenario configs/sorting-dynamic.toml --parcels 20 --steps 2000
sim singulation-paper-code --task singulation --scenario configs/singulation-s12-paper-code.toml --parcels 12 --steps 20000
sim singulation-rigid --task singulation --scenario configs/singulation-s12-rigid.toml --parcels 12 --steps 2000
sim pendulum --task pendulum --steps 20000
for env in box2d lshape2d box3d panda_stick panda_lshape; do
  sim "insertion-$env" --task insertion --env "$env" --steps 2000
done
rollout() { # name, args...
  local name=$1; shift
  "$bin" rollout "$@" --episodes 2 --seed 0 --json > "$out/summary/rollout-$name.json"
}
for c in greedy random zero; do rollout "singulation-$c" --task singulation --controller "$c"; done
for c in heuristic random zero; do rollout "sorting-$c" --task sorting --controller "$c"; done
for c in random zero; do rollout "pendulum-$c" --task pendulum --controller "$c"; done
for env in box2d lshape2d box3d panda_stick panda_lshape; do
  for c in linear_attractor scripted scripted_slide scripted_funnel; do
    rollout "insertion-$env-$c" --task insertion --env "$env" --controller "$c"
  done
done
for config in configs/*-ppo*.toml configs/*-sac*.toml; do
  name=$(basename "$config" .toml)
  [[ $name =~ $only && ! $name =~ $skip ]] || continue
  run="$out/runs/$name"
  rm -rf "$run"
  "$bin" train --config "$config" --steps "$steps" --out "$run" --json > "$run.log"
  ckpt=$(ls -d "$run"/step-* | tail -1)
  {
    echo "checkpoint $(basename "$ckpt")"
    (cd "$ckpt" && sha256sum ./*.safetensors)
    python3 - "$ckpt/manifest.json" <<'EOF'
import json, sys
m = json.load(open(sys.argv[1]))
for key in ("wall_s", "code_version"):
    m.pop(key, None)
print(json.dumps(m, sort_keys=True))
EOF
  } > "$out/summary/train-$name.txt"
  # The checkpoint's directory differs between two fingerprints; the rest must not.
  "$bin" eval --checkpoint "$ckpt" --episodes 2 --seed 0 --json |
    python3 -c "import json, sys; d = json.load(sys.stdin); d.pop('checkpoint', None); print(json.dumps(d, sort_keys=True))" \
    > "$out/summary/eval-$name.json"
done
echo "fingerprint of $bin in $out/summary"
