#!/usr/bin/env bash
# Reruns the tables of bench/notes/simulators.md and bench/notes/baselines.md (headline rows
# in BENCHMARKS.md): simulator throughput (Rust and the Python peer, side by side), VecEnv
# scaling, and the baselines' task metrics per scenario. Prints JSON lines.
# Usage: bench/run.sh [quick]   (quick: fewer steps and episodes)
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release -q -p actuate-cli
A=target/release/actuate
Q=${1:-full}
s() { if [ "$Q" = quick ]; then echo "$2"; else echo "$1"; fi; }

echo "# throughput"
for i in 1 2 3; do $A bench sim --task sorting --parcels 20 --steps "$(s 3000000 300000)" --json; done
$A bench sim --task sorting --parcels 20 --steps "$(s 3000000 300000)" --actions forward --json
$A bench sim --task sorting --scenario configs/sorting-stream-6000pph.toml --steps "$(s 2000000 200000)" --json
python3 bench/peers/kinematic_sorting.py --parcels 20 --steps "$(s 200000 20000)" --seed 0 --json
for i in 1 2 3; do $A bench sim --task singulation --scenario configs/singulation-s12-rigid.toml --parcels 12 --steps "$(s 200000 20000)" --json; done
$A bench sim --task singulation --scenario configs/singulation-s12-paper-code.toml --parcels 12 --steps "$(s 1000000 100000)" --json
$A bench sim --task sorting --scenario configs/sorting-dynamic.toml --parcels 20 --steps "$(s 20000 2000)" --json

echo "# rendering"
$A bench render --task singulation --width 640 --height 240 --json
$A bench render --task singulation --width 640 --height 240 --random-appearance --json
$A bench render --task sorting --width 240 --height 400 --random-appearance --json

echo "# vecenv scaling"
for t in 1 2; do $A bench sim --task sorting --parcels 20 --steps "$(s 3000000 300000)" --envs 64 --threads $t --json; done
for t in 1 2; do $A bench sim --task singulation --scenario configs/singulation-s12-rigid.toml --parcels 12 --steps "$(s 200000 20000)" --envs 16 --threads $t --json; done
for t in 1 2; do $A bench sim --task singulation --scenario configs/singulation-s12-paper-code.toml --parcels 12 --steps "$(s 1000000 100000)" --envs 64 --threads $t --json; done

echo "# baselines"
E=$(s 10 2)
for n in 05 07 09 12 15 20; do
  $A rollout --task singulation --scenario configs/singulation-s$n-paper-code.toml --controller greedy --episodes "$E" --seed 0 --json
done
$A rollout --task singulation --scenario configs/singulation-s12-rigid.toml --controller greedy --episodes "$E" --seed 0 --json
$A rollout --task singulation --scenario configs/singulation-s12-paper-code.toml --controller random --episodes "$E" --seed 0 --json
$A rollout --task sorting --scenario configs/sorting-table1.toml --controller heuristic --episodes "$(s 50 5)" --seed 0 --json
$A rollout --task sorting --scenario configs/sorting-table1.toml --controller random --episodes "$(s 50 5)" --seed 0 --json
for f in sorting-stream-6000pph sorting-two-modules sorting-dynamic sorting-envelopes-mixed; do
  $A rollout --task sorting --scenario configs/$f.toml --controller heuristic --episodes "$(s 3 1)" --seed 0 --json
done
