#!/usr/bin/env bash
# Regenerates the offline query data in .sqlx/ that lets crates/store build without a
# database: applies migrations/ to a scratch sqlite file (python3's sqlite3) and checks the
# store with DATABASE_URL pointing at it, which makes sqlx's macros write one JSON file per
# query into SQLX_OFFLINE_DIR. Run it after changing a query or a migration, and commit .sqlx/.
# (The same as `cargo sqlx prepare`, without installing sqlx-cli.)
set -euo pipefail
cd "$(dirname "$0")/.."
db=$(mktemp -d)/prepare.db
python3 - "$db" migrations/*.sql <<'PY'
import sqlite3, sys
db = sqlite3.connect(sys.argv[1])
for migration in sorted(sys.argv[2:]):
    db.executescript(open(migration).read())
db.commit()
PY
rm -rf .sqlx && mkdir .sqlx
# Touch the store so cargo re-expands its macros even when nothing else changed.
touch crates/store/src/lib.rs
DATABASE_URL="sqlite:$db" SQLX_OFFLINE_DIR="$PWD/.sqlx" cargo check -q -p actuate-store --all-targets
echo "$(ls .sqlx | wc -l) queries in .sqlx/"
