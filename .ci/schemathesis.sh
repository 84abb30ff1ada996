#!/usr/bin/env bash
# The OpenAPI document against the server (issue 29): starts `actuate up` (the binary the
# tests built) on a fresh data directory and a free port, runs schemathesis with every check
# for MAX_TIME seconds (default 240) from SEED (default 1), and fails on any failure.
#
#   .ci/schemathesis.sh [SCHEMATHESIS_BINARY]     # default: schemathesis on the PATH
set -euo pipefail
cd "$(dirname "$0")/.."
st=${1:-schemathesis}
bin=${ACTUATE:-target/debug/actuate}
[[ -x $bin ]] || cargo build -q -p actuate-cli
data=$(mktemp -d)
port=$(python3 -c 'import socket; s = socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])')
ACTUATE_TOKEN=schemathesis "$bin" up --data "$data" --bind "127.0.0.1:$port" > "$data/up.log" 2> "$data/up.err" &
up=$!
trap 'kill $up 2> /dev/null || true; wait $up 2> /dev/null || true; rm -rf "$data"' EXIT
url=http://127.0.0.1:$port
for _ in $(seq 100); do
  curl -sf "$url/readyz" > /dev/null && break
  sleep 0.2
done
curl -sf "$url/readyz" > /dev/null || { echo "actuate up did not get ready"; cat "$data/up.err"; exit 1; }
"$st" --config-file .ci/schemathesis.toml run "$url/api/v1/openapi.json" \
  -H 'Authorization: Bearer schemathesis' --checks all \
  --max-time "${MAX_TIME:-240}" --seed "${SEED:-1}" --no-color
# No request may have met a fault on our side.
if grep -E 'status=5[0-9]{2}' "$data/up.err"; then
  echo "the server answered 5xx during the run (above)"
  exit 1
fi
