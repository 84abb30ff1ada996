#!/usr/bin/env python3
"""Does PyBullet (the paper's physics) show LShape2D's friction lock, as our rapier does?

Replicates `push_from_the_shaft` of crates/tasks/tests/insertion.rs and the two tests on it
(`a_push_straight_at_the_goal_locks_on_friction_in_the_lshape_shaft`,
`a_firm_push_aimed_below_the_goal_slides_down_the_wall_and_into_the_foot`) in PyBullet:

* Geometry as `geometry::lshape` for `InsertionKind::Lshape2d` (stem 2 × 6 cm, foot 2 × 2 cm
  at the stem's bottom along +x, clearance c = 1 mm; shaft w = 4.1 cm, pocket reaching 2 cm
  further along +x under the overhang, 2.1 cm tall), everything in the goal frame (the peg's
  centre of mass at the goal is the origin). The hole is the 5 boxes `solid_around`
  cut until 2026-12-22 (the left wall in two at the pocket's top); `merged` below is the 4
  it cuts since, each wall one box. The planar parts are extruded along z: peg 2 cm thick, hole boxes 4 cm.
* The peg: a compound of 2 boxes, its base frame at its centre of mass, 0.1 kg, the exact
  inertia of the two boxes (PyBullet's own compound inertia is its AABB's; overridden).
* Friction: Bullet multiplies the two bodies' coefficients (rapier averages them), so the
  hole gets 1.0 and the peg μ; rolling and spinning friction 0, restitution 0, gravity off.
* Control as `planar.rs`: every 240 Hz step u = M·(Kp·(x_des − x) − Kd·ẋ), Kp 1600, Kd 80,
  for x, y (M = m) and θ (M = I_z), x_des fixed over the 12 steps of a 20 Hz policy step,
  x_des = x + Δx with Δx = gain · clip(aim − x, ±0.1 m, ±45°), aim = goal moved down by
  aim_below · |x|. Success as `pose::at_goal`: ‖p‖ ≤ 2 mm and |θ| ≤ 0.05 rad after a policy
  step; else the peg's height above the goal after 100 steps ("stall").
* Planar motion: variant `free` (the default) is PyBullet's default body for
  createMultiBody (a floating-base btMultiBody); after every physics step its pose is
  projected back on the plane (z = 0, tilt removed, yaw kept) and its velocity's z and
  angular x, y are zeroed. `maximal` is the same with useMaximalCoordinates (a btRigidBody).
  `joints` is an exact planar body instead: a fixed base, prismatic x, prismatic y and a
  revolute z joint through the centre of mass (reduced coordinates), the PD as joint forces.
  `iters200` and `erp0.02` are `free` with 200 solver iterations (default 50) and with
  contactERP 0.02 (default 0.08) and frictionERP 0.02 (default 0.2); `substeps4` is `free`
  with 4 physics substeps per 240 Hz step (the PD force held over them, as rapier's
  internal steps hold it). `merged` is `free` with the hole's left wall one box instead of
  two (cut at the pocket's top, y = −4 mm; `solid_around` since 2026-12-22): a seam in a flat wall where a
  box–box contact can take the lower box's top face as its normal. `both0.4` is `free` with
  lateralFriction μ on the hole too, so that Bullet's product gives μ² = 0.16.

Before the grid it checks the scene: the peg at its goal and entry poses touches nothing;
a peg resting in the goal pose stays there (zero actions, and pushes toward the goal); the
friction is μ (a peg pressed on the floor starts sliding at a push of μ times the press);
with μ = 0 the slow push from 2 cm gets in. A few seconds on one core.

    pip install pybullet==3.2.7 numpy
    python3 bench/experiments/pybullet-lshape-lock.py            # checks, then the grid
    python3 bench/experiments/pybullet-lshape-lock.py --trace    # also the default runs' paths
"""

import math
import sys

import pybullet as pb

# --- Geometry (crates/tasks/src/insertion/geometry.rs, fn lshape; Geometry::new) ---------
S, F, H, HF, C = 0.02, 0.02, 0.06, 0.02, 0.001  # stem, foot, height, foot height, clearance
BLOCK_HALF, BLOCK_FLOOR = 0.15, 0.03
PEG_HALF_Z, HOLE_HALF_Z = 0.01, 0.02  # extrusion along z (rapier2d has none)

# Peg, stem-centred: stem [−s/2, s/2] × [−h/2, h/2], foot [s/2, s/2 + f] × [−h/2, −h/2 + hf].
STEM = ((-S / 2, -H / 2), (S / 2, H / 2))
FOOT = ((S / 2, -H / 2), (S / 2 + F, -H / 2 + HF))


def area(b):
    return (b[1][0] - b[0][0]) * (b[1][1] - b[0][1])


def centre(b):
    return (0.5 * (b[0][0] + b[1][0]), 0.5 * (b[0][1] + b[1][1]))


COM = tuple(
    (centre(STEM)[i] * area(STEM) + centre(FOOT)[i] * area(FOOT)) / (area(STEM) + area(FOOT))
    for i in range(2)
)


def shifted(b, d):
    return ((b[0][0] + d[0], b[0][1] + d[1]), (b[1][0] + d[0], b[1][1] + d[1]))


PEG = [shifted(b, (-COM[0], -COM[1])) for b in (STEM, FOOT)]  # peg frame: origin at the COM

# Hole frame: top at y = 0; shaft [−w/2, w/2] × [−h + hf + c, 0], pocket [−w/2, w/2 + f] ×
# [−h, −h + hf + c]; the block [−0.15, 0.15] × [−h − 0.03, 0].
W = S + F + C
SHAFT = ((-W / 2, -H + HF + C), (W / 2, 1.0))
POCKET = ((-W / 2, -H), (W / 2 + F, -H + HF + C))
OUTER = ((-BLOCK_HALF, -H - BLOCK_FLOOR), (BLOCK_HALF, 0.0))
STEM_GOAL_X = W / 2 - C / 2 - S / 2
STEM_ENTRY_X = -W / 2 + C / 2 + S / 2
GOAL = (COM[0] + STEM_GOAL_X, COM[1] - H / 2)  # the peg's COM at the goal, hole frame
ENTRY_X = STEM_ENTRY_X - STEM_GOAL_X  # goal frame


def solid_around(outer, cavities):
    """geometry::solid_around in 2D: grid cells outside every cavity, runs along x merged."""
    def cuts(a):
        v = {outer[0][a], outer[1][a]}
        for c in cavities:
            v.add(min(max(c[0][a], outer[0][a]), outer[1][a]))
            v.add(min(max(c[1][a], outer[0][a]), outer[1][a]))
        return sorted(v)

    xs, ys = cuts(0), cuts(1)

    def solid(i, j):
        m = (0.5 * (xs[i] + xs[i + 1]), 0.5 * (ys[j] + ys[j + 1]))
        return not any(c[0][0] < m[0] < c[1][0] and c[0][1] < m[1] < c[1][1] for c in cavities)

    out = []
    for j in range(len(ys) - 1):
        run = None
        for i in range(len(xs)):
            s = i < len(xs) - 1 and solid(i, j)
            if s and run is None:
                run = i
            elif not s and run is not None:
                out.append(((xs[run], ys[j]), (xs[i], ys[j + 1])))
                run = None
    return out


HOLE = [shifted(b, (-GOAL[0], -GOAL[1])) for b in solid_around(OUTER, [SHAFT, POCKET])]
# The same solid with the left wall one box: `solid_around` cuts it at the pocket's top
# (y = −4 mm in the goal frame), a seam in a flat wall where box–box contacts can take the
# lower box's top face as the normal (the internal-edge problem of geometry.rs).
_L, _R = -W / 2 - GOAL[0], W / 2 + F - GOAL[0]  # the cavity's left wall, the pocket's end
_O = W / 2 - GOAL[0]  # the overhang's face
_Y0, _Y1, _YT = -H - GOAL[1], -H + HF + C - GOAL[1], -GOAL[1]  # floor, pocket top, top
_B0, _XL, _XR = -H - BLOCK_FLOOR - GOAL[1], -BLOCK_HALF - GOAL[0], BLOCK_HALF - GOAL[0]
HOLE_MERGED = [
    ((_XL, _B0), (_XR, _Y0)),  # floor
    ((_XL, _Y0), (_L, _YT)),  # left wall, whole height
    ((_R, _Y0), (_XR, _Y1)),  # the pocket's end
    ((_O, _Y1), (_XR, _YT)),  # the overhang and the shaft's right wall
]

# --- Control and physics defaults (config.rs) ---------------------------------------------
MASS, KP, KD = 0.1, 1600.0, 80.0
PHYSICS_HZ, SUBSTEPS, STEPS = 240.0, 12, 100
MAX_DM, MAX_DR = 0.1, math.pi / 4
SUCCESS_M, SUCCESS_RAD = 0.002, 0.05
BOUNDS_X, BOUNDS_TOP, BOUNDS_BELOW = 0.30, 0.50, 0.1


def exact_inertia():
    """Inertia of the two boxes about the COM (Ixx, Iyy, Izz), the peg extruded along z."""
    total = area(STEM) + area(FOOT)
    ix = iy = iz = 0.0
    t = 2 * PEG_HALF_Z
    for b in PEG:
        m = MASS * area(b) / total
        dx, dy = b[1][0] - b[0][0], b[1][1] - b[0][1]
        cx, cy = centre(b)
        ix += m * (dy * dy + t * t) / 12 + m * cy * cy
        iy += m * (dx * dx + t * t) / 12 + m * cx * cx
        iz += m * (dx * dx + dy * dy) / 12 + m * (cx * cx + cy * cy)
    return ix, iy, iz


INERTIA = exact_inertia()


def wrap(a):
    return (a + math.pi) % (2 * math.pi) - math.pi


def boxes(blocks, half_z):
    he = [[0.5 * (b[1][0] - b[0][0]), 0.5 * (b[1][1] - b[0][1]), half_z] for b in blocks]
    pos = [[centre(b)[0], centre(b)[1], 0.0] for b in blocks]
    return he, pos


class World:
    """One PyBullet world: the hole and the peg, in the goal frame, z the extrusion."""

    def __init__(self, mu, variant="free"):
        self.variant = variant
        self.c = pb.connect(pb.DIRECT)
        c = self.c
        pb.setGravity(0, 0, 0, physicsClientId=c)
        pb.setTimeStep(1.0 / PHYSICS_HZ, physicsClientId=c)
        if variant == "iters200":
            pb.setPhysicsEngineParameter(numSolverIterations=200, physicsClientId=c)
        if variant == "erp0.02":
            pb.setPhysicsEngineParameter(contactERP=0.02, frictionERP=0.02, physicsClientId=c)
        if variant == "substeps4":
            pb.setPhysicsEngineParameter(numSubSteps=4, physicsClientId=c)
        hole = HOLE_MERGED if variant == "merged" else HOLE
        he, pos = boxes(hole, HOLE_HALF_Z)
        hole_shape = pb.createCollisionShapeArray(
            [pb.GEOM_BOX] * len(hole), halfExtents=he, collisionFramePositions=pos,
            physicsClientId=c)
        self.hole = pb.createMultiBody(0.0, hole_shape, physicsClientId=c)
        he, pos = boxes(PEG, PEG_HALF_Z)
        peg_shape = pb.createCollisionShapeArray(
            [pb.GEOM_BOX] * len(PEG), halfExtents=he, collisionFramePositions=pos,
            physicsClientId=c)
        if variant == "joints":
            # Fixed base at the goal frame's origin; x, y prismatic, θ revolute through the COM.
            tiny = 1e-6
            self.peg = pb.createMultiBody(
                baseMass=0.0, baseCollisionShapeIndex=-1,
                linkMasses=[tiny, tiny, MASS],
                linkCollisionShapeIndices=[-1, -1, peg_shape],
                linkVisualShapeIndices=[-1, -1, -1],
                linkPositions=[[0, 0, 0]] * 3,
                linkOrientations=[[0, 0, 0, 1]] * 3,
                linkInertialFramePositions=[[0, 0, 0]] * 3,
                linkInertialFrameOrientations=[[0, 0, 0, 1]] * 3,
                linkParentIndices=[0, 1, 2],
                linkJointTypes=[pb.JOINT_PRISMATIC, pb.JOINT_PRISMATIC, pb.JOINT_REVOLUTE],
                linkJointAxis=[[1, 0, 0], [0, 1, 0], [0, 0, 1]],
                physicsClientId=c)
            self.link = 2
            for j in range(3):
                pb.changeDynamics(self.peg, j, jointDamping=0, physicsClientId=c)
            pb.changeDynamics(self.peg, 0, localInertiaDiagonal=[tiny] * 3, physicsClientId=c)
            pb.changeDynamics(self.peg, 1, localInertiaDiagonal=[tiny] * 3, physicsClientId=c)
            # Off with the default velocity motors: the joints are free but for our forces.
            pb.setJointMotorControlArray(self.peg, [0, 1, 2], pb.VELOCITY_CONTROL,
                                         forces=[0, 0, 0], physicsClientId=c)
        else:
            self.peg = pb.createMultiBody(
                baseMass=MASS, baseCollisionShapeIndex=peg_shape,
                baseInertialFramePosition=[0, 0, 0],
                useMaximalCoordinates=(variant == "maximal"), physicsClientId=c)
            self.link = -1
        self.pybullet_inertia = pb.getDynamicsInfo(self.peg, self.link, physicsClientId=c)[2]
        # Bullet's default body damping (0.04) off; a body's damping is set on its base (-1),
        # and in a call of its own (with angularDamping PyBullet drops a link's inertia).
        pb.changeDynamics(self.peg, -1, linearDamping=0, angularDamping=0, physicsClientId=c)
        # For a btRigidBody (maximal) the inertia alone zeroes the mass: give both. For a
        # btMultiBody giving the mass recomputes the inertia from the shape: give the inertia.
        extra = {"mass": MASS} if variant == "maximal" else {}
        pb.changeDynamics(self.peg, self.link, localInertiaDiagonal=list(INERTIA),
                          physicsClientId=c, **extra)
        info = pb.getDynamicsInfo(self.peg, self.link, physicsClientId=c)
        assert abs(info[0] - MASS) < 1e-12, info
        assert all(abs(a - b) < 1e-12 for a, b in zip(info[2], INERTIA)), info
        # Bullet's combined friction is the product of the two bodies': hole 1, peg μ (the
        # `both0.4` variant gives both μ, as if read per body: μ² = 0.16 for μ = 0.4).
        hole_mu = mu if variant == "both0.4" else 1.0
        for body, link, f in ((self.hole, -1, hole_mu), (self.peg, self.link, mu)):
            pb.changeDynamics(body, link, lateralFriction=f, spinningFriction=0,
                              rollingFriction=0, restitution=0, physicsClientId=c)
        self.max_out_of_plane = 0.0
        self.deepest = 0.0

    def close(self):
        pb.disconnect(self.c)

    def place(self, x, y, theta):
        c = self.c
        if self.variant == "joints":
            for j, q in enumerate((x, y, theta)):
                pb.resetJointState(self.peg, j, q, 0.0, physicsClientId=c)
        else:
            pb.resetBasePositionAndOrientation(
                self.peg, [x, y, 0], pb.getQuaternionFromEuler([0, 0, theta]),
                physicsClientId=c)
            pb.resetBaseVelocity(self.peg, [0, 0, 0], [0, 0, 0], physicsClientId=c)

    def state(self):
        """(x, y, θ), (ẋ, ẏ, θ̇)."""
        c = self.c
        if self.variant == "joints":
            js = pb.getJointStates(self.peg, [0, 1, 2], physicsClientId=c)
            return tuple(s[0] for s in js), tuple(s[1] for s in js)
        p, q = pb.getBasePositionAndOrientation(self.peg, physicsClientId=c)
        v, w = pb.getBaseVelocity(self.peg, physicsClientId=c)
        m = pb.getMatrixFromQuaternion(q)
        theta = math.atan2(m[3], m[0])
        return (p[0], p[1], theta), (v[0], v[1], w[2])

    def project(self):
        """Back on the plane: z = 0, no tilt, no out-of-plane velocity (not for `joints`)."""
        if self.variant == "joints":
            return
        c = self.c
        p, q = pb.getBasePositionAndOrientation(self.peg, physicsClientId=c)
        v, w = pb.getBaseVelocity(self.peg, physicsClientId=c)
        m = pb.getMatrixFromQuaternion(q)
        tilt = math.hypot(m[2], m[5])  # the body z axis's x, y components (R02, R12)
        self.max_out_of_plane = max(self.max_out_of_plane, abs(p[2]), tilt)
        theta = math.atan2(m[3], m[0])
        pb.resetBasePositionAndOrientation(
            self.peg, [p[0], p[1], 0], pb.getQuaternionFromEuler([0, 0, theta]),
            physicsClientId=c)
        pb.resetBaseVelocity(self.peg, [v[0], v[1], 0], [0, 0, w[2]], physicsClientId=c)

    def substep(self, target, extra=(0.0, 0.0)):
        """One 240 Hz period of the impedance law toward target (x, y, θ); `extra`: a force
        (x, y) added on top, newtons (the friction check)."""
        c = self.c
        (x, y, th), (vx, vy, w) = self.state()
        ax = KP * (target[0] - x) - KD * vx
        ay = KP * (target[1] - y) - KD * vy
        alpha = KP * wrap(target[2] - th) - KD * w
        fx, fy, tau = MASS * ax + extra[0], MASS * ay + extra[1], INERTIA[2] * alpha
        if self.variant == "joints":
            pb.setJointMotorControlArray(self.peg, [0, 1, 2], pb.TORQUE_CONTROL,
                                         forces=[fx, fy, tau], physicsClientId=c)
        else:
            p, _ = pb.getBasePositionAndOrientation(self.peg, physicsClientId=c)
            pb.applyExternalForce(self.peg, -1, [fx, fy, 0], p, pb.WORLD_FRAME,
                                  physicsClientId=c)
            pb.applyExternalTorque(self.peg, -1, [0, 0, tau], pb.WORLD_FRAME,
                                   physicsClientId=c)
        pb.stepSimulation(physicsClientId=c)
        self.project()
        for cp in pb.getContactPoints(self.peg, self.hole, physicsClientId=c):
            self.deepest = max(self.deepest, -cp[8])

    def touching(self):
        return len(pb.getClosestPoints(self.peg, self.hole, 0.0, physicsClientId=self.c)) > 0


def at_goal(pose):
    return math.hypot(pose[0], pose[1]) <= SUCCESS_M and abs(pose[2]) <= SUCCESS_RAD


def out_of_bounds(pose):
    return abs(pose[0]) > BOUNDS_X or pose[1] > BOUNDS_TOP or pose[1] < -BOUNDS_BELOW


def toward(pose, aim):
    """pose::toward, planar: the clipped action from pose to aim (x, y, θ)."""
    clip = lambda v, m: max(-m, min(m, v))
    return (clip(aim[0] - pose[0], MAX_DM), clip(aim[1] - pose[1], MAX_DM),
            clip(wrap(aim[2] - pose[2]), MAX_DR))


def commanded(pose, action):
    """Pose::commanded: x_des = x + Δx (the action clipped)."""
    clip = lambda v, m: max(-m, min(m, v))
    return (pose[0] + clip(action[0], MAX_DM), pose[1] + clip(action[1], MAX_DM),
            pose[2] + clip(action[2], MAX_DR))


def push_from_the_shaft(mu, height, gain, aim_below, variant="free", trace=False):
    """The test's helper: ("in", steps) | ("oob", steps) | ("stall", (x, y, θ)), and the world's
    deepest contact penetration and out-of-plane drift per step."""
    w = World(mu, variant)
    try:
        w.place(ENTRY_X, height, 0.0)
        assert not w.touching(), "the entry pose touches the hole"
        for k in range(STEPS):
            pose = w.state()[0]
            aim = (0.0, -aim_below * abs(pose[0]), 0.0)
            a = [gain * v for v in toward(pose, aim)]
            target = commanded(pose, a)
            for _ in range(SUBSTEPS):
                w.substep(target)
            pose = w.state()[0]
            if trace:
                print(f"    step {k + 1:3d}: x {pose[0] * 1e3:7.2f} mm  y {pose[1] * 1e3:7.2f} mm"
                      f"  θ {math.degrees(pose[2]):6.2f}°")
            if out_of_bounds(pose):
                return ("oob", k + 1), w.deepest, w.max_out_of_plane
            if at_goal(pose):
                return ("in", k + 1), w.deepest, w.max_out_of_plane
        return ("stall", w.state()[0]), w.deepest, w.max_out_of_plane
    finally:
        w.close()


# --- Checks of the scene -------------------------------------------------------------------


def check_geometry():
    print(f"peg COM in the stem-centred frame {COM[0] * 1e3:.2f}, {COM[1] * 1e3:.2f} mm; "
          f"goal (hole frame) {GOAL[0] * 1e3:.2f}, {GOAL[1] * 1e3:.2f} mm; "
          f"entry x {ENTRY_X * 1e3:.2f} mm (goal frame)")
    print("peg boxes (goal frame, at the goal):",
          [tuple(tuple(round(v * 1e3, 2) for v in c) for c in b) for b in PEG])
    print("hole boxes (goal frame):",
          [tuple(tuple(round(v * 1e3, 2) for v in c) for c in b) for b in HOLE])
    print("hole boxes, `merged`:",
          [tuple(tuple(round(v * 1e3, 2) for v in c) for c in b) for b in HOLE_MERGED])
    area_of = lambda bs: sum(area(b) for b in bs)
    ok = abs(area_of(HOLE) - area_of(HOLE_MERGED)) < 1e-12
    w = World(0.4)
    print(f"inertia about the COM: exact {tuple(f'{v:.4g}' for v in INERTIA)}, "
          f"PyBullet's (replaced) {tuple(f'{v:.4g}' for v in w.pybullet_inertia)} kg·m²")
    print("engine parameters:", pb.getPhysicsEngineParameters(physicsClientId=w.c))
    w.close()
    for variant in ("free", "merged"):
        w = World(0.4, variant)
        for name, (x, y) in (("goal", (0.0, 0.0)), ("entry", (ENTRY_X, 0.0)),
                             ("entry 2 cm up", (ENTRY_X, 0.02))):
            w.place(x, y, 0.0)
            d = pb.getClosestPoints(w.peg, w.hole, 0.01, physicsClientId=w.c)
            gap = min(cp[8] for cp in d) if d else float("inf")
            print(f"  {variant}, at the {name}: closest peg–hole distance {gap * 1e3:.3f} mm")
            ok &= gap >= -1e-9
        # Resting at the goal on the floor: down by 0.1 mm must touch.
        w.place(0.0, -1e-4, 0.0)
        ok &= w.touching()
        w.close()
    return ok


def check_rest(variant):
    """The peg in the goal pose under zero actions, then under π_BASE's push toward the goal,
    must stay within the success tolerance (and near its start)."""
    w = World(0.4, variant)
    w.place(0.0, 0.0, 0.0)
    worst = 0.0
    for mode in ("zero", "toward"):
        for _ in range(STEPS):
            pose = w.state()[0]
            a = (0.0, 0.0, 0.0) if mode == "zero" else toward(pose, (0.0, 0.0, 0.0))
            target = commanded(pose, a)
            for _ in range(SUBSTEPS):
                w.substep(target)
            pose = w.state()[0]
            worst = max(worst, math.hypot(pose[0], pose[1]))
            if not at_goal(pose):
                w.close()
                return False, worst, pose
    pose = w.state()[0]
    w.close()
    return True, worst, pose


def check_friction(variant):
    """Press the peg onto the floor at the goal with N (PD holding x, y, θ at the goal but for
    an extra −N in y) and add a force F toward −x (out of the pocket; 5 mm free), F/N swept:
    the ratio where it starts to slide is the friction coefficient in force."""
    n = MASS * 10.0  # 1 N
    onset = None
    for ratio in [0.30, 0.35, 0.38, 0.39, 0.41, 0.42, 0.45, 0.50]:
        w = World(0.4, variant)
        w.place(0.0, 0.0, 0.0)
        # Constant forces, no PD on x, y (it would resist the push); the PD holds θ.
        for _ in range(240):
            (x, y, th), (vx, vy, om) = w.state()
            fx = -ratio * n
            fy = -n
            tau = INERTIA[2] * (KP * wrap(-th) - KD * om)
            if variant == "joints":
                pb.setJointMotorControlArray(w.peg, [0, 1, 2], pb.TORQUE_CONTROL,
                                             forces=[fx, fy, tau], physicsClientId=w.c)
            else:
                p, _ = pb.getBasePositionAndOrientation(w.peg, physicsClientId=w.c)
                pb.applyExternalForce(w.peg, -1, [fx, fy, 0], p, pb.WORLD_FRAME,
                                      physicsClientId=w.c)
                pb.applyExternalTorque(w.peg, -1, [0, 0, tau], pb.WORLD_FRAME,
                                       physicsClientId=w.c)
            pb.stepSimulation(physicsClientId=w.c)
            w.project()
        x = w.state()[0][0]
        w.close()
        slid = x < -1e-3
        if slid and onset is None:
            onset = ratio
    return onset


RAPIER = {
    # (μ, h, gain, aim_below): what tests/insertion.rs asserts of our rapier physics.
    (0.4, 0.02, 0.1, 0.0): "stall 6–10 mm",
    (0.4, 0.05, 0.1, 0.0): "stall 6–10 mm",
    (0.4, 0.02, 1.0, 0.0): "stall 2–10 mm",
    (0.4, 0.05, 1.0, 0.0): "stall 2–10 mm",
    (0.4, 0.02, 1.0, 1.0): "in",
    (0.4, 0.05, 1.0, 1.0): "in",
    (0.4, 0.02, 0.1, 1.0): "wedged < 1 mm",
    (0.4, 0.05, 0.1, 1.0): "wedged < 1 mm",
    (0.0, 0.02, 0.1, 0.0): "in",
    (0.0, 0.05, 0.1, 0.0): "in",  # since each wall is one box (2026-12-22)
}


def fmt(result):
    kind, v = result
    if kind == "stall":
        return f"{v[1] * 1e3:5.2f} mm ({v[0] * 1e3:+.1f}, {math.degrees(v[2]):+.1f}°)"
    return f"{kind} @{v}"


def main():
    trace = "--trace" in sys.argv
    variants = ["free", "maximal", "joints", "iters200", "erp0.02", "substeps4", "merged",
                "both0.4"]
    print("== scene checks")
    ok = check_geometry()
    print(f"  peg fits at goal and entry, floor under the goal: {ok}")
    for v in variants:
        rest_ok, worst, pose = check_rest(v)
        mu_onset = check_friction(v)
        zero, deep, drift = push_from_the_shaft(0.0, 0.02, 0.1, 0.0, v)
        print(f"  {v:9s}: rests at the goal {rest_ok} (drift ≤ {worst * 1e3:.3f} mm); "
              f"slides at F/N ≥ {mu_onset} (μ 0.4); μ = 0 push from 2 cm: {fmt(zero)}")
    print()
    print("== push_from_the_shaft: stall height y above the goal (x, θ at the end) or 'in @steps'")
    grid = [(0.4, h, g, a) for a in (0.0, 1.0) for g in (0.1, 1.0) for h in (0.02, 0.05)]
    grid += [(0.0, h, g, 0.0) for g in (0.1, 1.0) for h in (0.02, 0.05)]
    header = f"{'μ':>4} {'h':>5} {'gain':>4} {'aim':>3} | {'rapier':15s}"
    print(header + "".join(f" | {v:27s}" for v in variants) + " | pen. free")
    deepest, drift = {v: 0.0 for v in variants}, {v: 0.0 for v in variants}
    for key in grid:
        mu, h, g, a = key
        row = f"{mu:4.1f} {h:5.2f} {g:4.1f} {a:3.0f} | {RAPIER.get(key, '—'):15s}"
        for v in variants:
            r, d, o = push_from_the_shaft(mu, h, g, a, v)
            deepest[v] = max(deepest[v], d)
            drift[v] = max(drift[v], o)
            row += f" | {fmt(r):27s}"
            if v == "free":
                pen = d
        print(row + f" | {pen * 1e3:.3f} mm", flush=True)
    print()
    print("deepest contact penetration over the grid (mm):",
          {v: round(deepest[v] * 1e3, 3) for v in variants})
    print("largest out-of-plane drift in one step before projection (m or rad):",
          {v: f"{drift[v]:.2e}" for v in variants})
    if trace:
        for key in [(0.4, 0.02, 0.1, 0.0), (0.4, 0.02, 1.0, 1.0), (0.4, 0.02, 0.1, 1.0)]:
            print(f"\n== trace, free, μ h gain aim = {key}")
            push_from_the_shaft(*key, "free", trace=True)


if __name__ == "__main__":
    main()
