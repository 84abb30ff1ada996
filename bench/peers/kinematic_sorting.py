#!/usr/bin/env python3
"""Plain-Python peer of the kinematic AMS sorting env, for the comparison in BENCHMARKS.md.

It mirrors, step for step, the Rust code it is compared with:

- crates/tasks/src/sorting/kinematic.rs: `AmsLayout` (cell lookup, slot order k = i + j*n)
  and `kinematic_step` (seed 001 Algorithm 1: the cell under the barycentre drives the
  parcel, feed below the module, the outfeed shortcut past it, the lateral-overlap rule, the
  8-step bisection that shortens a blocked move, the insertion sort that keeps parcels
  leading first);
- crates/tasks/src/sorting/env.rs: the part of `SortingEnv::step_into` that runs every step
  (action validation and clipping, the kinematic step, exit crossings with the gap to the
  nearest parcel ahead, the reward, removal at the end of the rewarding area, the jam check,
  `KeepPresent` arrivals via `drop_on_module`, the 4N cell-state observation), and `reset`;
- crates/tasks/src/sorting/reward.rs: `gap_reward` (seed 001 Algorithm 2);
- crates/cli/src/bench.rs: `actuate bench sim --task sorting --parcels K` (a pool of 64
  pre-sampled random actions, warm-up, timed loop, auto-reset as `VecEnv` does).

Scenario: the defaults of crates/tasks/src/sorting/config.rs and the `sorting-seed001`
parcel distribution of crates/tasks/src/conveyor/generator.rs.

Standard library only, plain loops, one process: the point is to measure a plain-Python
version of the same model. Randomness comes from `random.Random`, so the streams differ
from Rust's ChaCha8; the distributions are the same. Arithmetic is in Python floats
(f64) where Rust uses f32.

    python3 bench/peers/kinematic_sorting.py --parcels 20 --steps 200000 --seed 0 --json
"""

import argparse
import json
import math
import os
import platform
import random
import sys
import time

# --- Scenario (config.rs defaults) -----------------------------------------------------

ROWS = 5  # n, along travel
COLUMNS = 5  # m, across
CELL_M = 0.2
MODULES = 1
DT_S = 0.05
SPEED_MAX_MPS = 2.0
ANGLE_RANGE_RAD = (0.0, math.pi)
FEED_SPEED_MPS = 0.5
OUTFEED_SPEED_MPS = 1.0
REWARD_AREA_M = 1.0
MAX_EPISODE_STEPS = 2000
GAIN = float(ROWS * COLUMNS)  # ScoreGain::Cells, G = N
SCORE_CAP = 6.0
BONUS = 20.0
BONUS_MIN_PARCELS = 3
MIN_GAP_M = 0.0
JAM_AFTER_S = 5.0
MIN_SPACING_M = 0.02  # only used by the feed's spawn_one, not by KeepPresent

# sorting-seed001 (generator.rs)
LONG_SIDE_M = (0.05, 0.45)
SHORT_SIDE_M = (0.05, 0.45)  # max capped at the long side drawn
MASS_KG = (0.05, 2.0)
LONG_SIDE_ALONG_TRAVEL = 0.5

CELL_STATE_DIM = 4

# kinematic.rs
TOUCH_M = 1e-6  # below a micrometre rectangles touch, they do not overlap
BISECTIONS = 8  # 1/256 of the move


class Parcel:
    """A parcel (conveyor/parcel.rs), axis-aligned: the kinematic model never rotates."""

    __slots__ = ("id", "size_x", "size_y", "mass", "x", "y", "vx", "vy")

    def __init__(self, pid, size_x, size_y, mass, x, y, vx, vy):
        self.id = pid
        self.size_x = size_x
        self.size_y = size_y
        self.mass = mass
        self.x = x
        self.y = y
        self.vx = vx
        self.vy = vy

    def y_min(self):
        return self.y - 0.5 * self.size_y

    def y_max(self):
        return self.y + 0.5 * self.size_y


class AmsLayout:
    """Geometry of the AMS matrix and its feed and outfeed (kinematic.rs `AmsLayout`)."""

    def __init__(self):
        self.width_m = COLUMNS * CELL_M
        self.cell_m = CELL_M
        self.rows = ROWS
        self.columns = COLUMNS
        self.modules = MODULES
        self.exit_y_m = ROWS * MODULES * CELL_M
        self.feed_speed_mps = FEED_SPEED_MPS
        self.outfeed_speed_mps = OUTFEED_SPEED_MPS
        self.inv_cell = 1.0 / CELL_M
        self.slots = [self._compute_slot(c) for c in range(self.cells())]

    def cells(self):
        return self.rows * self.columns * self.modules

    def cell_at(self, x, y):
        """The cell under (x, y) as global_row * columns + column, None off the module."""
        if y < 0.0 or y >= self.exit_y_m or x < 0.0 or x >= self.width_m:
            return None
        gi = min(int(y * self.inv_cell), self.rows * self.modules - 1)
        j = min(int(x * self.inv_cell), self.columns - 1)
        return gi * self.columns + j

    def slot(self, cell):
        return self.slots[cell]

    def _compute_slot(self, cell):
        # Module by module, inside a module seed 001 eq. 3: k = i + j*n.
        gi, j = cell // self.columns, cell % self.columns
        module, i = gi // self.rows, gi % self.rows
        return module * self.rows * self.columns + i + j * self.rows


class KinematicScratch:
    """Buffers of the kinematic step (kinematic.rs `KinematicScratch`)."""

    def __init__(self, cells):
        self.prev_y = []
        self.xs = []
        self.ys = []
        self.hxs = []
        self.hys = []
        self.cell_v = [(0.0, 0.0)] * cells
        self.cell_stamp = [0] * cells
        self.stamp = 0
        self.near = []


def blocked(x, y, hx, hy, s):
    """Whether a box at (x, y) with half extents (hx, hy) overlaps any stored box laterally:
    both penetrations above TOUCH_M and the x one no larger than the y one. A box whose x is
    NaN (the moving parcel itself) is skipped, since NaN compares false."""
    xs, ys, hxs, hys = s.xs, s.ys, s.hxs, s.hys
    for q in range(len(xs)):
        pen_x = hx + hxs[q] - abs(x - xs[q])
        pen_y = hy + hys[q] - abs(y - ys[q])
        if pen_x > TOUCH_M and pen_y > TOUCH_M and pen_x <= pen_y:
            return True
    return False


def blocked_near(x, y, hx, hy, s):
    """`blocked` over the boxes listed in s.near only."""
    xs, ys, hxs, hys = s.xs, s.ys, s.hxs, s.hys
    for q in s.near:
        pen_x = hx + hxs[q] - abs(x - xs[q])
        pen_y = hy + hys[q] - abs(y - ys[q])
        if pen_x > TOUCH_M and pen_y > TOUCH_M and pen_x <= pen_y:
            return True
    return False


def shorten_move(x0, y0, x1, y1, hx, hy, s):
    """The longest collision-free part of the move (x0, y0) -> (x1, y1) against s.near: first
    shorten only the lateral component, then, if the forward motion itself is blocked, the
    whole move. (x0, y0) is free by the invariant."""
    lo, hi = 0.0, 1.0
    if not blocked_near(x0, y1, hx, hy, s):
        for _ in range(BISECTIONS):
            mid = 0.5 * (lo + hi)
            if not blocked_near(x0 + mid * (x1 - x0), y1, hx, hy, s):
                lo = mid
            else:
                hi = mid
        return x0 + lo * (x1 - x0), y1
    for _ in range(BISECTIONS):
        mid = 0.5 * (lo + hi)
        if not blocked_near(x0 + mid * (x1 - x0), y0 + mid * (y1 - y0), hx, hy, s):
            lo = mid
        else:
            hi = mid
    return x0 + lo * (x1 - x0), y0 + lo * (y1 - y0)


def kinematic_step(layout, dt, actions, parcels, s):
    """Advances `parcels` (sorted by y, leading first) by one step under `actions` (clipped,
    [a_r, a_v] per cell in slot order); keeps them sorted. Afterwards s.prev_y holds each
    parcel's y before the step, in the parcels' new order."""
    n = len(parcels)
    s.prev_y = [p.y for p in parcels]
    s.xs = [p.x for p in parcels]
    s.ys = [p.y for p in parcels]
    s.hxs = [0.5 * p.size_x for p in parcels]
    s.hys = [0.5 * p.size_y for p in parcels]
    s.stamp += 1  # Python ints do not wrap

    exit_y = layout.exit_y_m
    width = layout.width_m
    for k in range(n):
        p = parcels[k]
        if p.y >= exit_y:
            # Past the module every parcel advances at the same fixed speed: it moves in
            # lockstep with those ahead and away from all behind, so it cannot collide.
            y = p.y + dt * layout.outfeed_speed_mps
            p.y = y
            p.vx = 0.0
            p.vy = layout.outfeed_speed_mps
            s.ys[k] = y
            continue
        hx, hy = 0.5 * p.size_x, 0.5 * p.size_y
        cell = layout.cell_at(p.x, p.y)
        if cell is not None:
            # Evaluate each cell's velocity once per step, and only where a parcel is.
            if s.cell_stamp[cell] != s.stamp:
                a = 2 * layout.slot(cell)
                angle, speed = actions[a], actions[a + 1]
                s.cell_v[cell] = (speed * math.cos(angle), speed * math.sin(angle))
                s.cell_stamp[cell] = s.stamp
            vx, vy = s.cell_v[cell]
        else:
            vx, vy = 0.0, layout.feed_speed_mps
        x0, y0 = p.x, p.y
        x1 = min(max(x0 + dt * vx, hx), width - hx)
        y1 = y0 + dt * vy
        # Exclude the parcel itself from the test.
        s.xs[k] = math.nan
        if not blocked(x1, y1, hx, hy, s):
            x, y = x1, y1
        else:
            # Only boxes within reach of the move can block it.
            rx, ry = hx + abs(x1 - x0), hy + abs(y1 - y0)
            near = []
            for j in range(n):
                if abs(s.xs[j] - x0) < rx + s.hxs[j] and abs(s.ys[j] - y0) < ry + s.hys[j]:
                    near.append(j)
            s.near = near
            x, y = shorten_move(x0, y0, x1, y1, hx, hy, s)
        s.xs[k] = x
        s.ys[k] = y
        p.x = x
        p.y = y
        p.vx = (x - x0) / dt
        p.vy = (y - y0) / dt

    # Insertion sort by y, leading first (nearly sorted already: O(n) in practice).
    prev_y = s.prev_y
    for i in range(1, n):
        j = i
        while j > 0 and parcels[j - 1].y < parcels[j].y:
            parcels[j - 1], parcels[j] = parcels[j], parcels[j - 1]
            prev_y[j - 1], prev_y[j] = prev_y[j], prev_y[j - 1]
            j -= 1


def gap_reward(intervals, gain, cap, bonus, bonus_min_parcels):
    """Seed 001 Algorithm 2 over (y_min, y_max) of the parcels in the rewarding area
    (reward.rs `gap_reward`); sorts `intervals` by centroid in place."""
    if len(intervals) < 2:
        return 0.0
    intervals.sort(key=lambda iv: iv[0] + iv[1])
    # Gaps at or above d_cap score the cap: skip their arctan.
    if gain > 0.0:
        a = (cap - gain) / (10.0 * gain)
        if a >= 0.5 * math.pi:
            d_cap = math.inf
        elif a <= -0.5 * math.pi:
            d_cap = -math.inf
        else:
            d_cap = math.tan(a)
    else:
        d_cap = math.inf
    worst = math.inf
    all_apart = True
    for k in range(len(intervals) - 1):
        d = intervals[k + 1][0] - intervals[k][1]
        if d >= d_cap:
            score = cap
        else:
            score = min(10.0 * gain * math.atan(d) + gain, cap)
        worst = min(worst, score)
        all_apart = all_apart and d >= 0.0
    if all_apart and len(intervals) >= bonus_min_parcels:
        worst += bonus
    return worst


def gap_to_nearest_ahead(back, others):
    """conveyor/metrics.rs: the least gap from `back` (y_min, y_max) to an interval whose
    centre is ahead of back's centre; None when there is none."""
    c = 0.5 * (back[0] + back[1])
    gap = None
    for o in others:
        if 0.5 * (o[0] + o[1]) > c:
            g = o[0] - back[1]
            if gap is None or g < gap:
                gap = g
    return gap


def draw_parcel(rng):
    """One draw of `sorting-seed001` (generator.rs): (length along travel, width across,
    mass), RNG calls in the Rust order: long, short, orientation, mass."""
    long_side = uniform(rng, LONG_SIDE_M[0], LONG_SIDE_M[1])
    short_side = uniform(rng, SHORT_SIDE_M[0], min(SHORT_SIDE_M[1], long_side))
    along = rng.random() < LONG_SIDE_ALONG_TRAVEL
    length, width = (long_side, short_side) if along else (short_side, long_side)
    mass = uniform(rng, MASS_KG[0], MASS_KG[1])
    return length, width, mass


def uniform(rng, lo, hi):
    return lo if hi <= lo else lo + (hi - lo) * rng.random()


class SortingEnv:
    """The kinematic sorting env (env.rs `SortingEnv`) with `KeepPresent { parcels }`
    arrivals, the load `actuate bench sim --task sorting --parcels K` sets."""

    def __init__(self, keep_parcels, seed):
        self.keep_parcels = keep_parcels
        self.layout = AmsLayout()
        cells = self.layout.cells()
        self.action_low = []
        self.action_high = []
        for _ in range(cells):
            self.action_low += [ANGLE_RANGE_RAD[0], 0.0]
            self.action_high += [ANGLE_RANGE_RAD[1], SPEED_MAX_MPS]
        self.action_dim = 2 * cells
        self.scratch = KinematicScratch(cells)
        self.obs = [0.0] * (CELL_STATE_DIM * cells)
        self.reset(seed)

    # -- bookkeeping ------------------------------------------------------------------

    def reset(self, seed):
        self.rng = random.Random(seed)
        self.parcels = []
        self.next_id = 0
        self.steps = 0
        self.parcels_in = 0
        self.removed = 0
        self.time_s = 0.0
        self.still_steps = 0
        self.done = False
        self.clipped = []
        self.arrivals()
        self.write_obs()
        return list(self.obs)

    def parcels_on_module(self):
        exit_y = self.layout.exit_y_m
        count = 0
        for p in self.parcels:
            if 0.0 <= p.y < exit_y:
                count += 1
        return count

    def arrivals(self):
        # ArrivalConfig::KeepPresent: one try per missing parcel a step.
        on_module = self.parcels_on_module()
        missing = max(self.keep_parcels - on_module, 0)
        tries = 0
        while on_module < self.keep_parcels and tries < missing:
            tries += 1
            if self.drop_on_module():
                on_module += 1

    def drop_on_module(self):
        """Drops a new parcel at a random free spot of the module (no overlap with any
        parcel); returns whether it found one."""
        length, width, mass = draw_parcel(self.rng)
        sx, sy = width, length  # size_x is the draw's width, size_y its length
        hx, hy = 0.5 * sx, 0.5 * sy
        x = hx + max(self.layout.width_m - sx, 0.0) * self.rng.random()
        y = hy + max(self.layout.exit_y_m - sy, 0.0) * self.rng.random()
        for q in self.parcels:
            if abs(q.x - x) < 0.5 * q.size_x + hx and abs(q.y - y) < 0.5 * q.size_y + hy:
                return False
        self.insert(Parcel(self.next_id, sx, sy, mass, x, y, 0.0, 0.0))
        return True

    def insert(self, p):
        self.next_id += 1
        self.parcels_in += 1
        # Keep the list sorted by y, leading first: before the first parcel behind p.
        at = 0
        while at < len(self.parcels) and self.parcels[at].y >= p.y:
            at += 1
        self.parcels.insert(at, p)

    def write_obs(self):
        """4N cell states [x, y, w, l] in slot order; a cell shows its leading parcel."""
        v = self.obs
        for i in range(len(v)):
            v[i] = 0.0
        layout = self.layout
        for p in self.parcels:  # leading first; keep the first writer
            cell = layout.cell_at(p.x, p.y)
            if cell is not None:
                s = CELL_STATE_DIM * layout.slot(cell)
                if v[s + 2] == 0.0:
                    v[s] = p.x
                    v[s + 1] = p.y
                    v[s + 2] = p.size_x
                    v[s + 3] = p.size_y

    def validate(self, action):
        if len(action) != self.action_dim:
            raise ValueError(f"action length: expected {self.action_dim}, got {len(action)}")
        for i, a in enumerate(action):
            if not math.isfinite(a):
                raise ValueError(f"action[{i}] is not finite: {a}")

    # -- the step -----------------------------------------------------------------------

    def step(self, action):
        """One env step; returns (obs, reward, terminated, truncated, info)."""
        if self.done:
            raise RuntimeError("episode is over: call reset before step")
        self.validate(action)
        low, high = self.action_low, self.action_high
        self.clipped = [min(max(a, low[i]), high[i]) for i, a in enumerate(action)]
        dt = DT_S
        exit_y = self.layout.exit_y_m
        end = exit_y + REWARD_AREA_M

        kinematic_step(self.layout, dt, self.clipped, self.parcels, self.scratch)
        # The step reorders parcels; take their previous y in the new order.
        before_y = self.scratch.prev_y

        # Exits: barycentre crosses the exit; gap to the nearest parcel ahead.
        crossings = []
        for idx, p in enumerate(self.parcels):
            if before_y[idx] < exit_y <= p.y:
                me = (p.y_min(), p.y_max())
                ahead = [(q.y_min(), q.y_max()) for q in self.parcels if q.id != p.id and q.y >= exit_y]
                gap = gap_to_nearest_ahead(me, ahead)
                crossings.append((p.id, gap, gap is None or gap > MIN_GAP_M))

        # Algorithm 2 over the rewarding area.
        intervals = [(p.y_min(), p.y_max()) for p in self.parcels if exit_y <= p.y < end]
        reward = gap_reward(intervals, GAIN, SCORE_CAP, BONUS, BONUS_MIN_PARCELS)

        # Leave at the end of the rewarding area.
        i = 0
        while i < len(self.parcels):
            if self.parcels[i].y >= end:
                self.parcels.pop(i)
                self.removed += 1
            else:
                i += 1

        # Jam: parcels on the module and none of them moving.
        any_on_module = False
        moving = False
        for p in self.parcels:
            if 0.0 <= p.y < exit_y:
                any_on_module = True
                moving = moving or p.vx * p.vx + p.vy * p.vy > 1e-6
        self.still_steps = self.still_steps + 1 if (any_on_module and not moving) else 0
        jammed = JAM_AFTER_S > 0.0 and self.still_steps * dt >= JAM_AFTER_S

        self.steps += 1
        self.time_s += dt
        if not jammed:  # KeepPresent never runs out of parcels
            self.arrivals()
        terminated = jammed
        truncated = not terminated and self.steps >= MAX_EPISODE_STEPS
        self.done = terminated or truncated
        self.write_obs()
        info = {
            "step": self.steps,
            "parcels_in": self.parcels_in,
            "parcels_removed": self.removed,
            "parcels_present": len(self.parcels),
            "jammed": jammed,
            "crossings": crossings,
        }
        return list(self.obs), reward, terminated, truncated, info


def episode_seed(seed, index, episode):
    """vec_env.rs `episode_seed`: SplitMix64 of (seed, env index, episode)."""
    mask = (1 << 64) - 1
    z = (seed + index * 0x9E3779B97F4A7C15 + episode * 0xD1B54A32D192ED03) & mask
    z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & mask
    z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & mask
    return z ^ (z >> 31)


class SingleVecEnv:
    """What `VecEnv` does for one env in `bench sim`: check the action, step, and reset
    with the next episode's seed when the episode ends."""

    def __init__(self, env, seed):
        self.env = env
        self.seed = seed
        self.episode = 0
        self.last = None
        env.reset(episode_seed(seed, 0, 0))

    def step(self, action):
        self.env.validate(action)
        self.last = self.env.step(action)
        _, _, terminated, truncated, _ = self.last
        if terminated or truncated:
            self.episode += 1
            self.env.reset(episode_seed(self.seed, 0, self.episode))
        return self.last


def machine():
    model = "unknown CPU"
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    model = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    try:
        cores = len(os.sched_getaffinity(0))
    except AttributeError:
        cores = os.cpu_count() or 1
    return f"{model}, {cores} cores"


def bench(parcels, steps, seed):
    env = SortingEnv(parcels, seed)
    vec = SingleVecEnv(env, seed)
    dim = env.action_dim
    # A pool of random actions, sampled up front.
    rng = random.Random(seed)
    pool = []
    for _ in range(64):
        pool.append([env.action_low[i] + (env.action_high[i] - env.action_low[i]) * rng.random() for i in range(dim)])
    # Warm up: fill the module to its steady state.
    for r in range(min(max(steps // 20, 50), 2000)):
        vec.step(pool[r % len(pool)])
    exit_y = env.layout.exit_y_m
    parcel_steps = 0
    on_module = 0
    samples = 0
    start = time.perf_counter()
    for r in range(steps):
        _, _, _, _, info = vec.step(pool[r % len(pool)])
        parcel_steps += info["parcels_present"]
        if r % 16 == 0:
            samples += 1
            for p in env.parcels:
                if 0.0 <= p.y < exit_y:
                    on_module += 1
    wall = time.perf_counter() - start
    return {
        "task": "sorting",
        "fidelity": "kinematic",
        "implementation": "python-peer",
        "parcels": parcels,
        "seed": seed,
        "steps": steps,
        "wall_s": wall,
        "env_steps_per_s": steps / wall,
        "parcel_steps_per_s": parcel_steps / wall,
        "mean_parcels": parcel_steps / steps,
        "mean_parcels_on_module": on_module / samples,
        "python": f"{platform.python_implementation()} {platform.python_version()}",
        "machine": machine(),
    }


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--parcels", type=int, default=20, help="parcels kept on the module (KeepPresent)")
    ap.add_argument("--steps", type=int, required=True, help="env steps to time")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--json", action="store_true", help="print one JSON object")
    args = ap.parse_args(argv)
    if args.parcels < 1:
        ap.error("--parcels: need at least 1")
    if args.steps < 1:
        ap.error("--steps: need at least 1")
    v = bench(args.parcels, args.steps, args.seed)
    if args.json:
        print(json.dumps(v))
    else:
        print(f"sorting (kinematic, Python peer), {args.parcels} parcels kept on the module")
        print(f"env_steps_per_s        {v['env_steps_per_s']:.0f}")
        print(f"parcel_steps_per_s     {v['parcel_steps_per_s']:.0f}")
        print(f"mean parcels           {v['mean_parcels']:.1f}")
        print(f"mean parcels on module {v['mean_parcels_on_module']:.1f}")
        print(f"python                 {v['python']}")
        print(f"machine                {v['machine']}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
