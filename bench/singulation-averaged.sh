#!/usr/bin/env bash
# Reruns bench/notes/conveyor-learning.md "An averaged actor" and the 100-episode picks of "The best checkpoint
# picked by 100 evaluation episodes": trains residual S3-SAC with sac.actor_ema_tau (the
# decayed recipe, 10 in-training episodes) on SEEDS, two at a time; evaluates every
# checkpoint's averaged and trained actor (--trained-actor) on 100 episodes from seed
# 1,000,000 (the in-training episodes: the trained actor's pick by 100) and from seeds 0 and 1
# (the test sets); prints the table's counts and each seed's pick.
# Env: OUT (default /tmp/actuate-bench-averaged), SEEDS ("0 1 2 3 4 5"), TAU (0.0005).
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release -q -p actuate-cli
A=target/release/actuate
OUT=${OUT:-/tmp/actuate-bench-averaged}
SEEDS=${SEEDS:-0 1 2 3 4 5}
S09=configs/singulation-s09-paper-code.toml
SETS="sac.structure.lambda=0.2 scenario.reward.miss_penalty=10 sac.linear_lr_decay=true
  total_steps=90000 eval.episodes=10 eval.every_steps=10000 checkpoint_every_steps=10000
  eval.best_by=pass_rate sac.actor_ema_tau=${TAU:-0.0005}"
extra=(); for kv in $SETS; do extra+=(--set "$kv"); done
mkdir -p "$OUT"; pids=()
for s in $SEEDS; do
  rm -rf "${OUT:?}/seed$s"
  $A train --config configs/singulation-s3-residual-sac.toml --seed "$s" "${extra[@]}" \
    --max-minutes 30 --out "$OUT/seed$s" --json > "$OUT/seed$s.log" &
  pids+=($!); if [ "${#pids[@]}" -ge 2 ]; then wait "${pids[@]}"; pids=(); fi
done
[ "${#pids[@]}" -eq 0 ] || wait "${pids[@]}"
for s in $SEEDS; do for c in "$OUT/seed$s"/step-*; do
  for e in 1000000 0 1; do
    $A eval --checkpoint "$c" --trained-actor --scenario $S09 --episodes 100 --seed $e \
      --per-episode --json > "$c/raw-e$e.json"
    $A eval --checkpoint "$c" --scenario $S09 --episodes 100 --seed $e \
      --per-episode --json > "$c/ema-e$e.json"
  done
done; done
OUT="$OUT" SEEDS="$SEEDS" python3 - <<'PY'
import glob, json, os
out, seeds = os.environ["OUT"], os.environ["SEEDS"].split()
greedy = (0.9865, 0.9870)  # greedy's default on the 20-episode sets (bench/notes/conveyor-learning.md)
def eps(f): return [e["metrics"] for e in json.load(open(f))["per_episode"]]
def rate(ms, n): return sum(m["pass_rate"] for m in ms[:n]) / n
def pooled(ms): return sum(m["passed"] for m in ms) / sum(m["parcels_out"] for m in ms)
for kind in ("raw", "ema"):
    vals = []
    for s in seeds:
        cks = sorted(glob.glob(f"{out}/seed{s}/step-*"))
        for c in cks:
            vals.append((min(rate(eps(f"{c}/{kind}-e{e}.json"), 20) for e in (0, 1)),
                         [rate(eps(f"{c}/{kind}-e{e}.json"), 20) for e in (0, 1)]))
        if kind == "raw":
            pick = max(cks, key=lambda c: rate(eps(f"{c}/raw-e1000000.json"), 100))
            t = [eps(f"{pick}/raw-e{e}.json") for e in (0, 1)]
            print(json.dumps({"seed": s, "picked_by_100": os.path.basename(pick),
                              "20_episodes": [rate(m, 20) for m in t],
                              "100_pooled": [pooled(m) for m in t]}))
    print(json.dumps({"actor": "trained" if kind == "raw" else "averaged",
                      "worst_20": min(v for v, _ in vals),
                      "below_0.96": sum(v < 0.96 for v, _ in vals),
                      "at_least_0.985": sum(v >= 0.985 for v, _ in vals),
                      "beyond_greedy": sum(a > greedy[0] and b > greedy[1] for _, (a, b) in vals),
                      "checkpoints": len(vals)}))
PY
