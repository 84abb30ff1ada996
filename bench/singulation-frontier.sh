#!/usr/bin/env bash
# Reruns bench/notes/conveyor-learning.md "S3-SAC against greedy's frontier" (issue 3's singulation check): trains
# residual S3-SAC over greedy with λ 0.2 and a miss penalty of 10 on seed 000's 9-parcel
# scenario for 30 minutes, PAR seeds side by side (one core each); then evaluates every
# checkpoint of each run (the one best.json names, the highest in-training evaluation return
# or, with eval.best_by, metric,
# marked "best") and the greedy controller at several margins, on the same episodes (20 from
# seed 0 and 20 from seed 1). Prints one JSON line per evaluation.
# Env: OUT (default /tmp/actuate-bench-singulation), MINUTES (30), SEEDS ("0 1 2"),
#      MISS (10; the table's second run: MISS=30 SEEDS=0), LAMBDA (0.2),
#      MARGINS ("0.0 0.05 0.1 0.15 0.2 0.25 0.3 0.5"), EPISODES (20),
#      PAR (2: seeds trained at once), SETS (more train overrides, space-separated KEY=VALUE;
#      default none. The decayed runs picked by pass rate: SEEDS="0 1 2 3 4 5"
#      SETS="sac.linear_lr_decay=true total_steps=90000 eval.episodes=10 eval.every_steps=10000
#      checkpoint_every_steps=10000 eval.best_by=pass_rate"),
#      CONFIG (configs/singulation-s3-residual-sac.toml; the six seeds beyond greedy:
#      CONFIG=configs/singulation-s3-residual-sac-30min.toml SEEDS="0 1 2 3 4 5" EPISODES=100,
#      whose λ and penalty are the defaults here).
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release -q -p actuate-cli
A=target/release/actuate
OUT=${OUT:-/tmp/actuate-bench-singulation}
MINUTES=${MINUTES:-30}
SEEDS=${SEEDS:-0 1 2}
N=${EPISODES:-20}
S09=configs/singulation-s09-paper-code.toml
mkdir -p "$OUT"
extra=()
for kv in ${SETS:-}; do extra+=(--set "$kv"); done
pids=()
for s in $SEEDS; do
  rm -rf "${OUT:?}/seed$s"
  $A train --config "${CONFIG:-configs/singulation-s3-residual-sac.toml}" --seed "$s" \
    --set "sac.structure.lambda=${LAMBDA:-0.2}" --set "scenario.reward.miss_penalty=${MISS:-10}" \
    ${extra[@]+"${extra[@]}"} --max-minutes "$MINUTES" --out "$OUT/seed$s" --json > "$OUT/seed$s.log" &
  pids+=($!)
  if [ "${#pids[@]}" -ge "${PAR:-2}" ]; then wait "${pids[@]}"; pids=(); fi
done
[ "${#pids[@]}" -eq 0 ] || wait "${pids[@]}"
summary() { # label
  python3 -c "
import json, sys
d = json.load(sys.stdin)
m = d.get('metrics')
keep = {k: d[k] for k in ('pass_rate', 'pph', 'parcels_out', 'mean_return', 'jams') if k in d}
if m:
    keep = {k: m[k] for k in ('pass_rate', 'pph', 'efficiency_pph') if k in m}
    keep['pooled'] = d.get('pooled'); keep['mean_return'] = d['mean_return']
keep['run'] = '$1'
print(json.dumps(keep))"
}
for e in 0 1; do
  for s in $SEEDS; do
    best=$(python3 -c "import json; print(json.load(open('$OUT/seed$s/best.json'))['checkpoint'])")
    for c in "$OUT/seed$s"/step-*; do
      tag=$(basename "$c"); [ "$tag" = "$best" ] && tag="$tag, best"
      $A eval --checkpoint "$c" --scenario $S09 --episodes "$N" --seed "$e" --json | summary "seed $s $tag, episodes from seed $e"
    done
  done
  for m in ${MARGINS:-0.0 0.05 0.1 0.15 0.2 0.25 0.3 0.5}; do
    $A rollout --task singulation --scenario $S09 --set "greedy.margin=$m" --controller greedy \
      --episodes "$N" --seed "$e" --json | summary "greedy margin $m, episodes from seed $e"
  done
done
