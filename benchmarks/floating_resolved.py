"""A joint path for the light free-floating base by resolved rates (issue 23):
the probe's question (``floating_optimal.probe``: is there a path that
reaches the grasp frame on the base it turns, keeps the target in view and
the links clear?) answered by a feedback law instead of an optimisation,
so that it could run batched inside the planner (about 1 s a row here,
against 16 s for one start of the probe).

From θ(t_start), ``STEPS`` small joint steps, each the weighted damped
least-squares solution of, linearised at the step's start (``jax.jacfwd``
of the step itself, so the base's recoil is in every row):

- the end-effector's pose error (``log_error``) to an aim that starts
  ``STANDOFF`` out along the grasp frame's approach axis and reaches the
  grasp frame at ``AIM_END`` of the steps (the planner's guided aim), on
  the base as the path has moved it (the generalised Jacobian), weight 1;
- each capsule's clearance pushed back to ``CLEAR_ON`` when under it;
- each joint pushed back inside its limits (``LIMIT_MARGIN``);
- a weak pull toward the free-flying plan's capture configuration;

cut to at most ``STEP_FRAC`` of each joint's rate limit times the arm phase
over ``STEPS``, then the sight angle (``sight_angle``: the boresight's
angle to the line of sight from where the base floats, plus the target's
growth) held under ``SIGHT_ON`` of the FoV margin as a constraint (the
one-row KKT step on its boundary). The base moves with the momentum the
probe assumes (none), composed as ``floating_optimal.rotations`` does.
The path is then timed at a constant joint-rate fraction to fill the arm
phase (``timed``). A prototype, in a benchmark: nothing in ``jaxplan``
calls it. ``benchmarks/floating_shaped.py --path resolved`` flies it
through the planner's free-floating judge.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from jaxplan import attitude, kinematics
from jaxplan.potential import safe_norm

STEPS = 400
DEBUG = False  # print each step (jax.debug.print): the joints at their limits, +100 with the sight bound
SIGHT_ON = 0.8  # of the FoV margin: the sight angle's bound
CLEAR_ON = 0.03  # m: the clearance rows push below this
W_CLEAR = 10.0
LIMIT_MARGIN = 0.1  # rad inside the joint limits
DAMP = 1e-3
GAIN = 0.3  # of the remaining pose error asked per step, before the cut
STEP_FRAC = 0.85  # the path's rate fraction, before the timing stretches it
STANDOFF = 2.0  # m: the aim starts this far out along the grasp frame's approach axis (z) ...
AIM_END = 0.7  # ... and reaches the grasp frame at this fraction of the steps (the planner's guided aim)
W_POSTURE = 0.05  # the pull toward the free-flying plan's capture configuration, per joint


def sight_angle(A, r, d, radius):
    """``floating_optimal.sight_angle`` with finite derivatives where the
    boresight is on the line of sight (its ``norm`` of the cross product
    has none at 0)."""
    los = jnp.array([d, 0.0, 0.0], r.dtype) - r
    dist = safe_norm(los)
    bore = A[:, 0]
    ang = jnp.arctan2(safe_norm(jnp.cross(bore, los)), bore @ los)
    return ang + jnp.arcsin(jnp.minimum(radius / dist, 1.0)) - jnp.arcsin(jnp.minimum(radius / d, 1.0))


def log_error(T_ee, T_d):
    """[r_d − r_ee; θ â] with θ â the rotation vector of R_d R_eeᵀ (start
    frame): ``ik.pose_error``'s ½ vee(W − Wᵀ) is sin θ â, which vanishes at
    θ = 180° too, where a Gauss–Newton step on it converges to the flipped
    grasp."""
    W = T_d[:3, :3] @ T_ee[:3, :3].T
    v = 0.5 * jnp.array([W[2, 1] - W[1, 2], W[0, 2] - W[2, 0], W[1, 0] - W[0, 1]])
    sn = safe_norm(v)
    th = jnp.arctan2(sn, 0.5 * (jnp.trace(W) - 1.0))
    big = sn > 1e-9
    f = jnp.where(big, th / jnp.where(big, sn, 1.0), 1.0)
    return jnp.concatenate([T_d[:3, 3] - T_ee[:3, 3], f * v])


def _advance(C6, q, A, r, dq):
    """q + dq and the base (A: base now -> start frame, r in the start
    frame) after it, with the coupling at the step's midpoint."""
    xi = C6(q + 0.5 * dq) @ dq
    r = r + A @ xi[:3]
    A = A @ attitude.dcm(attitude.rotation_quat(xi[3:])).T
    return q + dq, A, r


def resolved_path(
    q0,
    Tf,
    C6,
    arm,
    d,
    radius,
    margin,
    clear,
    q_lo,
    q_hi,
    qd_max,
    T,
    q_goal,
    standoff=STANDOFF,
    sight_on=SIGHT_ON,
):
    """The path (STEPS + 1, N) from q0, its base (A, r) at every point,
    and figures: (peak sight angle, final pose miss m, least clearance m,
    path duration at the STEP_FRAC rate fraction s). ``Tf``: the grasp
    frame in the start base frame; ``margin``: the FoV margin at the
    station (rad); ``clear(T_b, q)``: the capsules' clearances on a base
    at T_b (the target's centre at the origin); ``T``: the arm phase (s);
    ``standoff``, ``sight_on``: ``STANDOFF`` and ``SIGHT_ON`` for this
    path (traced values allowed: ``floating_shaped --path variants``)."""
    n = q0.shape[0]
    dtype = q0.dtype
    eye = jnp.eye(4, dtype=dtype)
    at_target = jnp.array([d, 0.0, 0.0], dtype)
    cap = STEP_FRAC * qd_max * T / STEPS  # per-joint step bound

    def measures(q, A, r, dq, aim=Tf):
        q, A, r = _advance(C6, q, A, r, dq)
        Tb = eye.at[:3, :3].set(A).at[:3, 3].set(r)
        e = log_error(Tb @ kinematics.forward(arm, eye, q), aim)
        phi = sight_angle(A, r, d, radius)
        c = clear(eye.at[:3, :3].set(A).at[:3, 3].set(r - at_target), q)
        return e, phi, c, q

    def body(carry, k):
        q, A, r = carry
        z = jnp.zeros(n, dtype)
        off = standoff * jnp.maximum(0.0, 1.0 - k / (AIM_END * STEPS))
        aim = Tf.at[:3, 3].add(-off * Tf[:3, 2])
        e0, phi0, c0, _ = measures(q, A, r, z, aim)
        Je, gphi, Jc, _ = jax.jacfwd(lambda dq: measures(q, A, r, dq, aim))(z)
        # rows (J, target, weight): J dq ≈ target, in weighted least squares
        w_c = jnp.where(c0 < CLEAR_ON, W_CLEAR, 0.0)
        t_c = CLEAR_ON - c0
        lo, hi = q_lo + LIMIT_MARGIN, q_hi - LIMIT_MARGIN
        w_l = jnp.where((q < lo) | (q > hi), 10.0, 0.0)
        t_l = jnp.clip(q, lo, hi) - q
        I = jnp.eye(n, dtype=dtype)
        J = jnp.concatenate([Je, Jc, I, I])
        b = jnp.concatenate([-GAIN * e0, t_c, t_l, GAIN * (q_goal - q)])
        w_p = jnp.full(n, W_POSTURE, dtype)
        w = jnp.concatenate([jnp.ones(6, dtype), w_c, w_l, w_p]) ** 2
        M = (J.T * w) @ J + DAMP * I
        dq = jnp.linalg.solve(M, (J.T * w) @ b)
        dq = dq / jnp.maximum(1.0, jnp.max(jnp.abs(dq) / cap))
        # the sight angle as a constraint, phi0 + g dq <= phi_max: where the
        # unconstrained step breaks it, the step on its boundary (the one
        # row of the KKT system; a weighted row chatters on and off there)
        phi_max = sight_on * margin
        Mg = jnp.linalg.solve(M, gphi)
        viol = phi0 + gphi @ dq - phi_max
        dq = jnp.where(viol > 0, dq - Mg * viol / (gphi @ Mg + 1e-30), dq)
        dq = dq / jnp.maximum(1.0, jnp.max(jnp.abs(dq) / cap))
        if DEBUG:
            jax.debug.print(  # the step's sight angle, pose errors, least clearance, active rows, size
                "phi {a:.4f} ep {b:.4f} eo {f:.4f} c {c:.3f} active {d} dq {e:.4f}",
                a=phi0,
                b=jnp.linalg.norm(e0[:3]),
                f=jnp.linalg.norm(e0[3:]),
                c=jnp.min(c0),
                d=jnp.sum(w_l > 0) + 100 * (viol > 0),
                e=jnp.max(jnp.abs(dq)),
            )
        q, A, r = _advance(C6, q, A, r, dq)
        return (q, A, r), (q, A, r, phi0, jnp.min(c0), jnp.linalg.norm(e0[:3]))

    c0 = (q0, jnp.eye(3, dtype=dtype), jnp.zeros(3, dtype))
    (qf, Af, rf), (qs, As, rs, phis, cls, miss) = jax.lax.scan(body, c0, jnp.arange(STEPS, dtype=dtype))
    qs = jnp.concatenate([q0[None], qs])
    As = jnp.concatenate([c0[1][None], As])
    rs = jnp.concatenate([c0[2][None], rs])
    e_end, phi_end, c_end, _ = measures(qf, Af, rf, jnp.zeros(n, dtype))
    steps = jnp.max(jnp.abs(jnp.diff(qs, axis=0)) / qd_max, axis=1)  # s at the full rate
    dur = jnp.sum(steps) / STEP_FRAC
    figs = (
        jnp.maximum(jnp.max(phis), phi_end),
        jnp.linalg.norm(e_end[:3]),
        jnp.minimum(jnp.min(cls), jnp.min(c_end)),
        dur,
    )
    return qs, As, rs, figs


def timed(qs, qd_max, T, frac, h):
    """The path at the times ``frac`` (K,) of the arm phase T: (q, dq/dt),
    the path run at a constant rate fraction (each step's time its largest
    joint step over the joint's limit), stretched to fill T; linear between
    the path's points. The rate is the chord's over ±``h`` s (clipped to
    the phase), so that the waypoints' rates follow the path's mean
    direction, not one step's. A path longer than T at the full rate is
    compressed (its rates then exceed the limits: the judge finds it)."""
    steps = jnp.max(jnp.abs(jnp.diff(qs, axis=0)) / qd_max, axis=1) + 1e-12
    t = jnp.concatenate([jnp.zeros(1, qs.dtype), jnp.cumsum(steps)])
    t = t / t[-1] * T

    def at(tq):
        k = jnp.clip(jnp.searchsorted(t, tq, side="right") - 1, 0, qs.shape[0] - 2)
        u = ((tq - t[k]) / (t[k + 1] - t[k]))[:, None]
        return qs[k] + u * (qs[k + 1] - qs[k])

    tq = frac * T
    lo, hi = jnp.maximum(tq - h, 0.0), jnp.minimum(tq + h, T)
    return at(tq), (at(hi) - at(lo)) / (hi - lo)[:, None]
