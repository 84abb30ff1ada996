#!/usr/bin/env python3
"""The deepest overlap between two parcels over an `actuate rollout --trace` file.

Parcels are rotated rectangles (`w` along the parcel's own x, `l` along its y, `angle` in
radians); the overlap of a pair is the separating-axis depth, the least overlap of their
projections on the four edge normals (0 when they are apart). Prints the deepest overlap of
any pair at any step and where it happened.

    actuate rollout --task singulation --scenario configs/singulation-s12-rigid.toml \
        --controller random --episodes 1 --seed 5 --trace /tmp/t.jsonl --json
    python3 bench/rigid-overlap.py /tmp/t.jsonl
"""

import json
import math
import sys


def axes(p):
    c, s = math.cos(p["angle"]), math.sin(p["angle"])
    return [(c, s), (-s, c)]


def projection(p, ax):
    c, s = math.cos(p["angle"]), math.sin(p["angle"])
    hx, hy = 0.5 * p["w"], 0.5 * p["l"]
    r = abs(hx * (c * ax[0] + s * ax[1])) + abs(hy * (-s * ax[0] + c * ax[1]))
    m = p["x"] * ax[0] + p["y"] * ax[1]
    return m - r, m + r


def depth(a, b):
    d = math.inf
    for ax in axes(a) + axes(b):
        (a0, a1), (b0, b1) = projection(a, ax), projection(b, ax)
        d = min(d, min(a1, b1) - max(a0, b0))
    return max(d, 0.0)


def main(path):
    worst, where, steps = 0.0, None, 0
    with open(path) as f:
        for line in f:
            st = json.loads(line)
            ps = st["parcels"]
            steps += 1
            for i, a in enumerate(ps):
                for b in ps[i + 1 :]:
                    d = depth(a, b)
                    if d > worst:
                        worst, where = d, (st["episode"], st["step"], a["id"], b["id"])
    print(json.dumps({"steps": steps, "deepest_overlap_mm": round(1000 * worst, 1),
                      "at": {"episode": where[0], "step": where[1], "parcels": where[2:]} if where else None}))


if __name__ == "__main__":
    main(sys.argv[1])
