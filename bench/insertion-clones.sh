#!/usr/bin/env bash
# Reruns the cloned-policy rows of bench/notes/insertion.md ("Insertion → Learning", the 3D and Panda
# clones): for each config of bench/insertion-variants/ whose name matches ONLY (a regex),
# `actuate train` (the [demonstrations] fit, DAgger rounds where the config has them, then one
# PPO update at 1e-12, so step-0000000000 is the cloned policy), then 100 episodes of that
# checkpoint from 𝒯 and from 𝒢 (`actuate eval --episodes 100 --seed 7`). Prints one JSON line
# per row: the cloning's loss before → after, the controller's and each DAgger round's
# successes, the cloning's wall time, and success / steps to the goal / out of bounds / return
# from 𝒯 and 𝒢. BIN=path runs that binary instead of building one.
# Usage: ONLY='^(box3d|panda_stick|panda_lshape)-mlp-cloned600-funnel(-dagger3x30x200)?$' bench/insertion-clones.sh
set -euo pipefail
{
cd "$(dirname "$0")/.."
if [[ -z ${BIN:-} ]]; then cargo build --release -q -p actuate-cli; BIN=target/release/actuate; fi
OUT=${OUT:-/tmp/actuate-insertion-clones}
mkdir -p "$OUT"
for cfg in bench/insertion-variants/*.toml; do
  name=$(basename "$cfg" .toml)
  [[ $name =~ ${ONLY:?set ONLY to a regex of row names} ]] || continue
  grep -q '^\[demonstrations\]' "$cfg" || continue
  rm -rf "${OUT:?}/$name"
  "$BIN" train --config "$cfg" --out "$OUT/$name" --json > "$OUT/$name.log"
  t=$("$BIN" eval --checkpoint "$OUT/$name/step-0000000000" --episodes 100 --seed 7 --json)
  g=$("$BIN" eval --checkpoint "$OUT/$name/step-0000000000" --episodes 100 --seed 7 --region G --json)
  python3 - "$name" "$OUT/$name.log" "$t" "$g" <<'PY'
import json, sys
name, log, t, g = sys.argv[1], sys.argv[2], json.loads(sys.argv[3]), json.loads(sys.argv[4])
demo = next(d['demonstrations'] for d in map(json.loads, filter(lambda l: l.startswith('{'), open(log)))
            if 'demonstrations' in d)
m = lambda r: {**{k: round(r['metrics'][k]['mean'], 3) for k in ('success_rate', 'steps_to_goal', 'out_of_bounds')},
               'return': round(r['mean_return']['mean'], 3)}
print(json.dumps({'row': name, 'loss_before': round(demo['loss_before'], 5), 'loss_after': round(demo['loss_after'], 5),
                  'controller_reached_goal': demo['reached_goal'], 'demonstration_episodes': demo['episodes'],
                  'dagger_reached_goal': [r['reached_goal'] for r in demo['dagger']], 'samples': demo['samples'],
                  'wall_s': round(demo['wall_s'], 1), 'T': m(t), 'G': m(g)}))
PY
done
exit
}
