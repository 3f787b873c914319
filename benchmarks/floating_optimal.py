"""Can a joint path keep a free-floating base still? (issue 23) For each of
the first scenarios of a campaign (planned free-flying): the path from
θ(t_start) to the planned capture configuration is optimised (optax Adam)
to keep the base's peak rotation small. The path is the straight one plus
``--harmonics`` sine modes per joint (zero at both ends); the rotation is
the path integral of C(θ) dθ, C = −(H_b⁻¹ H_bm)_ω (the momentum ~0 at
t_start), composed over 300 steps; the objective is a soft maximum of the
rotation angle, with penalties on each joint's travel above ``--travel``
rad (θ̇_MAX · the arm phase, with a margin) and on |θ| above 4.6 rad.
Collisions, the base's translation and the capture IK on the rotated base
are left out: an existence probe, not a planner.

``--objective tilt``: the soft maximum of the boresight's tilt instead (the
FoV sees only where x̂ points; a roll about it keeps the target in view).
``--objective fov``: the boresight's angle to the line of sight as the base
also translates (the momentum's linear rows; the target at the station's
distance along x̂ at t_start), plus the growth of the half-angle its
bounding sphere subtends. ``--rates``: penalties at 90% of each joint's θ̇_MAX and θ̈_MAX over the arm
phase (the plan's, times ``--phase-scale``) instead of the travel bound, the
path at rest at both ends. ``--close``: the end configuration is free, and
the end-effector must reach the grasp frame on the base as the path turns
it (a penalty, ``--close-weight``, ramped up from 0 over the first half of
the iterations with ``--ramp``; the base's translation left out but with ``--objective fov``).
A row meets the probe when its angle is under that row's FoV margin (the
free-flying plan's), its end misses by < 5 cm and its peaks are within
the limits.

    python benchmarks/floating_optimal.py campaigns/envisat.yaml --n 8 \\
        --json benchmarks/floating-optimal-envisat-cpu2.json
    python benchmarks/floating_optimal.py campaigns/envisat.yaml --n 8 \\
        --objective tilt --rates --close --iters 600 \\
        --json benchmarks/floating-optimal-tilt-envisat-cpu2.json
"""

from __future__ import annotations

import argparse
import json
import time

import jaxplan

jaxplan.enable_x64()

import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402
import optax  # noqa: E402
from floating_paths import _angle, planned  # noqa: E402

from jaxplan import attitude, dynamics, kinematics  # noqa: E402
from jaxplan.campaign import load_campaign  # noqa: E402
from jaxplan.scenario import make_arm  # noqa: E402

STEPS = 300
CLEAR_EVERY = 12  # the clearance penalty's default stride over the STEPS steps: 25 configurations


def tilt_of(A):
    """The boresight's tilt (rad): the angle between the base's x̂ now and at
    t_start (A: base now → base at t_start). Rolling about x̂ keeps the
    target in view; only the tilt moves it in the FoV."""
    return jnp.arctan2(jnp.linalg.norm(A[1:, 0]), A[0, 0])


def rotations(C, qs):
    """The base attitude A after every step of the polyline qs (K, N)
    (base now → base at t_start), composed with the midpoint C (the
    angular rows of the coupling), and the base's position in the start
    frame with ``C`` giving all six rows."""

    def step(c, k):
        A, r = c
        dq, qm = qs[k + 1] - qs[k], 0.5 * (qs[k + 1] + qs[k])
        xi = C(qm) @ dq
        if xi.shape[0] == 6:
            r = r + A @ xi[:3]
            xi = xi[3:]
        A = A @ attitude.dcm(attitude.rotation_quat(xi)).T
        return (A, r), (A, r)

    c0 = (jnp.eye(3, dtype=qs.dtype), jnp.zeros(3, qs.dtype))
    return jax.lax.scan(step, c0, jnp.arange(qs.shape[0] - 1))[1]


def sight_angle(A, r, d, radius):
    """How far the target's bounding sphere moves toward the FoV's edge (rad):
    the angle between the boresight A x̂ and the line of sight from the base
    (at r, start frame) to the target's centre (at d x̂), plus the growth of
    the half-angle the sphere subtends."""
    los = jnp.array([d, 0.0, 0.0], r.dtype) - r
    dist = jnp.linalg.norm(los)
    bore = A[:, 0]
    ang = jnp.arctan2(jnp.linalg.norm(jnp.cross(bore, los)), bore @ los)
    return ang + jnp.arcsin(jnp.minimum(radius / dist, 1.0)) - jnp.arcsin(jnp.minimum(radius / d, 1.0))


def path_basis(sv, a):
    """``shaped_path``'s sine modes (K, harmonics) and blend (K,) at sv."""
    if a.rates or a.close:  # at rest at q0; zero slope at both ends
        modes = [jnp.sin((j + 1) * jnp.pi * sv) * jnp.sin(jnp.pi * sv) for j in range(a.harmonics)]
        return jnp.stack(modes, 1), 3 * sv**2 - 2 * sv**3
    return jnp.stack([jnp.sin((j + 1) * jnp.pi * sv) for j in range(a.harmonics)], 1), sv


def shaped_path(q0, qf, c, sv, a):
    """The probe's path at the path parameters sv (K,): the blend from q0 to
    qf + c[-1] plus the sine modes c[:-1] (``path_basis``)."""
    basis, blend = path_basis(sv, a)
    return q0 + blend[:, None] * (qf + c[-1] - q0) + basis @ c[:-1]


def probe(
    C, q0, qf, key, a, arm=None, T=None, C6=None, d=None, radius=None, clear=None, end_rates=None, c_init=None
):
    """Optimise the path from q0 to qf; returns the peak rotation and tilt
    (rad), the largest travel (rad), and with ``a.close`` the end
    configuration's position miss on the turned base (m), with ``a.rates``
    the peak rate and acceleration over the arm phase T (rad/s, rad/s²);
    the least clearance (m; +inf without ``clear``); and the path's
    coefficients (``shaped_path``). ``clear(T_b, q)``: the arm's least
    clearance at configuration q on a base at T_b (the start frame, the
    target's centre at its origin); with ``a.clear_weight`` > 0 its
    shortfall below ``a.clear_margin`` is penalised at every
    ``CLEAR_EVERY``-th step. ``end_rates(A, r, q)``: the largest joint rate
    (a fraction of its limit) that the capture needs at the path's end
    configuration q on the base turned by A and moved by r (start frame);
    with ``a.rate_weight`` > 0 its excess over 0.9 is penalised, ramped
    like the closing; returned after the least clearance (NaN without).
    ``c_init``: the coefficients to start from instead of the random ones
    drawn from ``key``."""
    sv = jnp.linspace(0.0, 1.0, STEPS + 1)
    h = 1.0 / STEPS
    Tf = kinematics.forward(arm, jnp.eye(4, dtype=q0.dtype), qf) if a.close else None

    def path(c):  # c[-1]: the end configuration's offset (zero unless a.close)
        return shaped_path(q0, qf, c, sv, a)

    def measures(c):
        qs = path(c)
        r = None
        if a.objective == "fov":  # the base's translation too
            A, r = rotations(C6, qs)
            tilt = jax.vmap(lambda A, r: sight_angle(A, r, d, radius))(A, r)
        else:
            A = rotations(C, qs)[0]
            tilt = jax.vmap(tilt_of)(A)
        rot = jax.vmap(_angle)(A)
        travel = jnp.sum(jnp.abs(jnp.diff(qs, axis=0)), axis=0)
        miss = jnp.zeros((), qs.dtype)
        pose = jnp.zeros((), qs.dtype)
        if a.close:  # the grasp frame, fixed while the base turns by A[-1] about its origin
            Ab = jnp.eye(4, dtype=qs.dtype).at[:3, :3].set(A[-1].T)
            if a.objective == "fov":  # and moved by r (start frame)
                Ab = Ab.at[:3, 3].set(-A[-1].T @ r[-1])
            goal, ee = Ab @ Tf, kinematics.forward(arm, jnp.eye(4, dtype=qs.dtype), qs[-1])
            miss = jnp.linalg.norm(ee[:3, 3] - goal[:3, 3])
            pose = jnp.sum((ee[:3] - goal[:3]) ** 2)
        v = jnp.diff(qs, axis=0) / (h * T) if a.rates else jnp.zeros((1,) + q0.shape, qs.dtype)
        acc = jnp.diff(qs, 2, axis=0) / (h * T) ** 2 if a.rates else jnp.zeros((1,) + q0.shape, qs.dtype)
        cl = jnp.full((1,), jnp.inf, qs.dtype)
        if clear is not None:
            if r is None:  # the base's translation: the momentum's linear rows
                A, r = rotations(C6, qs)
            Ts = jnp.zeros((A.shape[0], 4, 4), qs.dtype).at[:, :3, :3].set(A).at[:, 3, 3].set(1.0)
            Ts = Ts.at[:, :3, 3].set(r - jnp.array([d, 0.0, 0.0], qs.dtype))
            every = getattr(a, "clear_every", CLEAR_EVERY)
            cl = jax.vmap(clear)(Ts[every - 1 :: every], qs[every::every])
        frac = jnp.full((), jnp.nan, qs.dtype)
        if end_rates is not None:
            if r is None:
                A, r = rotations(C6, qs)
            frac = end_rates(A[-1], r[-1], qs[-1])
        return rot, tilt, travel, qs, miss, pose, jnp.abs(v), jnp.abs(acc), cl, frac

    def loss(c, w):
        rot, tilt, travel, qs, _, pose, v, acc, cl, frac = measures(c)
        ang = rot if a.objective == "rotation" else tilt
        soft = 0.02 * jnp.log(jnp.mean(jnp.exp(ang / 0.02)))
        out = soft + 10 * jnp.sum(jax.nn.relu(jnp.abs(qs) - 4.6) ** 2) + w * pose
        if a.rates:  # the limits with a 10% margin, the profiles' own
            out = out + 1e5 * jnp.mean(jax.nn.relu(v - 0.9 * a.qd_max) ** 2)
            out = out + 1e6 * jnp.mean(jax.nn.relu(acc - 0.9 * a.qdd_max) ** 2)
        else:
            out = out + 10 * jnp.sum(jax.nn.relu(travel - a.travel) ** 2)
        if getattr(a, "tilt_cap", 0.0) > 0:  # a hard-ish cap under the FoV margin, beside the soft maximum
            out = out + 1e3 * jnp.sum(jax.nn.relu(ang - a.tilt_cap) ** 2)
        if clear is not None and getattr(a, "clear_weight", 0.0) > 0:
            out = out + a.clear_weight * jnp.sum(jax.nn.relu(a.clear_margin - cl) ** 2)
        if end_rates is not None and getattr(a, "rate_weight", 0.0) > 0:
            out = out + (w / a.close_weight) * a.rate_weight * jax.nn.relu(frac - 0.9) ** 2
        return out

    opt = optax.adam(a.lr)
    c = 0.1 * jax.random.normal(key, (a.harmonics, q0.shape[0]), q0.dtype)
    c = jnp.concatenate([c, jnp.zeros_like(c[:1])])
    if c_init is not None:
        c = c_init

    # The closing weight ramped up from 0 (``--ramp``): the path first finds a
    # small tilt, then is pulled to the grasp frame on the base it turns.
    frac = jnp.arange(a.iters, dtype=q0.dtype) / a.iters
    weights = a.close_weight * (jnp.minimum(1.0, 2.0 * frac) ** 2 if a.ramp else jnp.ones_like(frac))

    def it(carry, w):
        c, st = carry
        g = jax.grad(loss)(c, w)
        if not a.close:
            g = g.at[-1].set(0.0)
        up, st = opt.update(g, st)
        return (optax.apply_updates(c, up), st), None

    (c, _), _ = jax.lax.scan(it, (c, opt.init(c)), weights)
    rot, tilt, travel, _, miss, _, v, acc, cl, frac = measures(c)
    return jnp.max(rot), jnp.max(tilt), jnp.max(travel), miss, jnp.max(v), jnp.max(acc), jnp.min(cl), frac, c


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("campaign")
    ap.add_argument("--n", type=int, default=8)
    ap.add_argument("--harmonics", type=int, default=6)
    ap.add_argument("--travel", type=float, default=10.0, help="largest joint travel, rad (no --rates)")
    ap.add_argument("--iters", type=int, default=300)
    ap.add_argument("--lr", type=float, default=0.02)
    ap.add_argument("--objective", choices=("rotation", "tilt", "fov"), default="rotation")
    ap.add_argument("--rates", action="store_true", help="the rate and accel limits over the arm phase")
    ap.add_argument("--phase-scale", type=float, default=1.0, help="the arm phase this many times the plan's")
    ap.add_argument("--close", action="store_true", help="end where the grasp frame is on the turned base")
    ap.add_argument("--close-weight", type=float, default=3.0)
    ap.add_argument("--ramp", action="store_true", help="the closing weight ramped up over the first half")
    ap.add_argument("--json")
    a = ap.parse_args()
    out, C = planned(a.campaign, a.n)
    s = load_campaign(a.campaign).scenario
    arm = make_arm(s)
    a.qd_max, a.qdd_max = jnp.asarray(s.arm.qd_max), jnp.asarray(s.arm.qdd_max)
    inertia = jnp.asarray(s.chaser.inertia)

    def C6(q):
        Hb, Hbm = dynamics.momentum_matrices(arm, s.chaser.mass, inertia, q)
        return -jnp.linalg.solve(Hb, Hbm)

    radius = float(s.target.radius)
    run = jax.jit(lambda q0, qf, k, T, d: probe(C, q0, qf, k, a, arm, T, C6, d, radius))
    rows = []
    for i in range(a.n):
        t = time.time()
        q0, qf = jnp.asarray(out["q_way"][i, 0]), jnp.asarray(out["q_way"][i, -1])
        T = a.phase_scale * float(out["t_way"][i, -1] - out["t_way"][i, 0])
        d = float(np.linalg.norm(out["base_way"][i, 0]))  # the station's distance to the target
        pk, tl, tr, miss, vm, am = (float(x) for x in run(q0, qf, jax.random.key(0), T, d)[:6])
        margin = float(out["fov_margin_deg"][i])
        ang = np.rad2deg(pk if a.objective == "rotation" else tl)
        ok = ang < margin
        if a.close:
            ok = ok and miss < 0.05
        if a.rates:
            ok = ok and vm <= float(jnp.max(a.qd_max)) and am <= float(jnp.max(a.qdd_max))
        row = {"row": i, "peak_rotation_deg": float(np.rad2deg(pk)), "max_travel_rad": tr}
        row.update(peak_tilt_deg=float(np.rad2deg(tl)), fov_margin_deg=margin, meets=bool(ok))
        if a.close:
            row["end_miss_m"] = miss
        if a.rates:
            row.update(arm_phase_s=T, peak_rate=vm, peak_accel=am)
        rows.append(row)
        dt = time.time() - t
        extra = f", end miss {miss:.3f} m" if a.close else ""
        extra += f", peak rate {vm:.3f} rad/s, accel {am:.4f} rad/s^2" if a.rates else ""
        print(
            f"{i}: peak base rotation {np.rad2deg(pk):.2f} deg, tilt {np.rad2deg(tl):.2f} deg, "
            f"joint travel {tr:.2f} rad{extra} ({dt:.0f} s)"
        )
    pk = np.array([r["peak_rotation_deg"] for r in rows])
    args = {k: v for k, v in vars(a).items() if k not in ("qd_max", "qdd_max")}
    res = {"campaign": a.campaign, "args": args}
    res.update(rows=rows, under_8p6_deg=int(np.sum(pk < 8.6)), meets=int(sum(r["meets"] for r in rows)))
    res["under_8.6_deg"] = res.pop("under_8p6_deg")
    print(f"peak rotation under the 8.6 deg FoV margin: {res['under_8.6_deg']} of {a.n}")
    print(f"{a.objective} under the row's FoV margin, all constraints met: {res['meets']} of {a.n}")
    if a.json:
        with open(a.json, "w") as f:
            json.dump(res, f, indent=1)


if __name__ == "__main__":
    main()
