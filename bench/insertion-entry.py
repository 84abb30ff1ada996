#!/usr/bin/env python3
"""How a policy or controller reaches LShape2D's opening, from `--trace` files.

    actuate eval --checkpoint DIR --episodes 100 --seed 7 --json --trace T.jsonl
    actuate rollout --task insertion --env lshape2d --region T --controller C \
        --episodes 100 --seed 7 --json --trace T.jsonl
    python3 bench/insertion-entry.py T.jsonl [T2.jsonl ...]

For each episode: success (the peg's origin within 2 mm of the goal at the end, the env's
default tolerance), and at the first step with the peg's lowest point below the opening's
top (its origin below y = 60 mm) the lateral error to the shaft's column e (mm) and the
rotation θ (degrees). Above the opening (origin between 65 and 110 mm, 0.3 mm < |e| <
5 mm) it reports how much of the lateral error one step removes, 1 − e_next/e, and how far
the peg descends in that step: a funnel removes the error before it descends.

LShape2D's numbers (crates/tasks/src/insertion/geometry.rs, 1 mm clearance): the peg's
origin is its centre of mass; in the goal frame the shaft's column is x = −20 mm and the
peg's lowest point is 25 mm below its origin, the opening's top at y = 35 mm.
"""
import collections
import json
import math
import sys

COLUMN_X = -0.020
OPENING_Y = 0.060  # origin height at which the peg's lowest point reaches the top
GOAL_TOL = 0.002


def episodes(path):
    eps = collections.defaultdict(list)
    with open(path) as f:
        for line in f:
            d = json.loads(line)
            eps[d["episode"]].append(d["obs"])
    return [eps[k] for k in sorted(eps)]


def theta_deg(o):
    return math.degrees(math.atan2(o[6], o[3]))


def quantiles(v):
    v = sorted(v)
    q = lambda f: v[min(len(v) - 1, int(f * len(v)))]
    return f"median {q(0.5):+.2f}, 10–90 % {q(0.1):+.2f} … {q(0.9):+.2f}"


for path in sys.argv[1:]:
    eps = episodes(path)
    entry = {True: [], False: []}
    removed, descent = [], []
    for obs in eps:
        ok = math.hypot(obs[-1][0], obs[-1][1]) < GOAL_TOL
        k = next((i for i, o in enumerate(obs) if o[1] < OPENING_Y), None)
        if k is not None:
            o = obs[k - 1] if k > 0 else obs[k]
            entry[ok].append(((o[0] - COLUMN_X) * 1e3, theta_deg(o)))
        for a, b in zip(obs, obs[1:]):
            e = a[0] - COLUMN_X
            if 0.065 < a[1] < 0.110 and 3e-4 < abs(e) < 5e-3:
                removed.append(1 - (b[0] - COLUMN_X) / e)
                descent.append((a[1] - b[1]) * 1e3)
    n_ok = len(entry[True])
    print(f"{path}: {len(eps)} episodes, {n_ok} reached the goal")
    for ok in (True, False):
        if entry[ok]:
            es = [abs(e) for e, _ in entry[ok]]
            ts = [abs(t) for _, t in entry[ok]]
            print(
                f"  {'succeeded' if ok else 'failed':9} ({len(es)}), the step before the opening: "
                f"|e| mm {quantiles(es)}; |θ|° {quantiles(ts)}"
            )
    if removed:
        print(
            f"  above the opening, 0.3–5 mm off the column ({len(removed)} steps): share of e "
            f"removed per step {quantiles(removed)}; descent mm/step {quantiles(descent)}"
        )
    else:
        print("  above the opening: no step 0.3–5 mm off the column")
