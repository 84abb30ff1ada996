#!/usr/bin/env bash
# The frozen insertion variants trained by two binaries, from two revisions of the variant
# files, for a few thousand steps: their checkpoints' tensors must be byte-identical. One row
# per base of bench/insertion-variants/bases/ (the first row that extends it), the cloning of
# the demonstration rows made short by the same --set on both sides.
#
#   bench/variants-ab.sh OLD_BINARY OLD_REVISION NEW_BINARY [STEPS=2048]
#
# e.g. the change that made the rows deltas over bases (issue 29):
#   bench/variants-ab.sh /tmp/actuate-330f86e 330f86e target/release/actuate
set -euo pipefail
old=$(realpath "${1:?old binary}"); rev=${2:?old revision}; new=$(realpath "${3:?new binary}")
steps=${4:-2048}
cd "$(dirname "$0")/.."
work=$(mktemp -d)
# The old files beside the new ones (same depth, so their relative paths hold).
frozen=bench/.variants-ab-$$
mkdir -p "$frozen"
trap 'rm -rf "$frozen" "$work"' EXIT
short=(--set demonstrations.episodes=3 --set demonstrations.epochs=3)
for base in bench/insertion-variants/bases/*.toml; do
  row=$(grep -l "^extends = \"bases/$(basename "$base")\"" bench/insertion-variants/*.toml | head -1) || continue
  name=$(basename "$row" .toml)
  git show "$rev:bench/insertion-variants/$name.toml" > "$frozen/$name.toml"
  extra=()
  if grep -q '^\[demonstrations\]' <("$new" train --config "$row" --print-config); then
    extra=("${short[@]}")
    grep -q '^dagger_rounds = [1-9]' <("$new" train --config "$row" --print-config) &&
      extra+=(--set demonstrations.dagger_episodes=2 --set demonstrations.dagger_epochs=2)
  fi
  "$old" train --config "$frozen/$name.toml" --steps "$steps" "${extra[@]}" --out "$work/old-$name" --json > /dev/null
  "$new" train --config "$row" --steps "$steps" "${extra[@]}" --out "$work/new-$name" --json > /dev/null
  a=$(ls -d "$work/old-$name"/step-* | tail -1); b=$(ls -d "$work/new-$name"/step-* | tail -1)
  if cmp -s "$a/model.safetensors" "$b/model.safetensors" && cmp -s "$a/train.safetensors" "$b/train.safetensors"; then
    echo "same $(basename "$base" .toml): $name $(basename "$a")"
  else
    echo "DIFFERENT $(basename "$base" .toml): $name"; status=1
  fi
done
exit "${status:-0}"
