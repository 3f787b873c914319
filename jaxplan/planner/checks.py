"""Phase 5, the checks: every failure mode of SPEC §2.5 that the joint
trajectory decides, on the whole continuous trajectory (eqs. 6–8 exactly on
every segment's profile, clearances and manipulability at ``substeps``
points a segment, the FoV over the timeline up to t_f, and with
``static.dynamics`` the joint torques and the base's hold wrench at those
points and on both sides of every switching instant), and
``joint_state``, which evaluates that same exact trajectory at any times.

Between waypoints each joint follows the minimum-acceleration
double-integrator profile that joins the two states in Δt_int with
|θ̇| ≤ margin·θ̇_MAX (``profiles.segment``); its peaks are exact, so eqs.
(7)–(8) are checked on the continuous trajectory, not at samples. The
checks use the limits themselves, not the margins the plan is built for.

Jerk-limited (``static.jerk``, ``arm.qddd_max``), the arm executes the
moving average over τ of a primitive of such segments (``profiles``, jerk
limit): eqs. (7)–(8) are checked on the primitive's exact peaks, which
bound the executed trajectory's, and eq. (6) on the primitive's range over
[t_start − τ, t_f], which holds the executed range (both sound, never
lower than the executed value; the range errs by at most |θ̇_f| τ/2 at the
end). The jerk is then at most 2·θ̈_MAX/τ ≤ θ⃛_MAX wherever JOINT_ACCEL is
not set, so it needs no check of its own. Clearances, manipulability and
the dynamics are evaluated on the executed trajectory.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp

from .. import dynamics, kinematics, los, profiles
from .clearance import clearance_of_q_soa
from .floating import fov_rows, kept_momentum, peak_drift
from .horizon import Timeline, base_at
from .params import PlanParams, PlanStatic


def trajectory_segments(q_way, qd_way, T, qd_cap, tau=None) -> profiles.Segment:
    """The profiles of the N_int segments between waypoints, (N_int, N) each;
    with a jerk window ``tau``, those of the primitive (``profiles.chain_primitive``)."""
    if tau is None:
        return profiles.segment(q_way[:-1], qd_way[:-1], q_way[1:], qd_way[1:], T, qd_cap[None])
    q_p, T_seg = profiles.chain_primitive(q_way, qd_way, T, tau)
    return profiles.segment(q_p[:-1], qd_way[:-1], q_p[1:], qd_way[1:], T_seg[:, None], qd_cap[None])


def _field(o, name):
    return jnp.asarray(o[name] if isinstance(o, dict) else getattr(o, name))


def joint_state(outcome, t):
    """(θ, θ̇, θ̈) of a scenario's joint trajectory at times ``t`` (s, any
    shape; clipped to [t_start, t_f]): the exact trajectory the checks judge.

    ``outcome`` is one scenario's ``Outcome``, or a row of ``run_scenarios``
    (a mapping with ``t_way``, ``q_way``, ``qd_way``, ``qd_cap`` and, since
    issue 23, ``jerk_window``: where it is > 0, the jerk-limited trajectory,
    ``profiles.evaluate_chain``). Returns arrays of shape ``t.shape + (N,)``.
    Before t_start the arm is at rest at θ(t_start)."""
    t_way, q_way, qd_way = _field(outcome, "t_way"), _field(outcome, "q_way"), _field(outcome, "qd_way")
    qd_cap = _field(outcome, "qd_cap")
    t = jnp.clip(jnp.asarray(t, t_way.dtype), t_way[0], t_way[-1])
    plain = _segment_state(t_way, q_way, qd_way, qd_cap, t)
    has = (isinstance(outcome, dict) and "jerk_window" in outcome) or hasattr(outcome, "jerk_window")
    if not has:
        return plain
    tau = _field(outcome, "jerk_window")
    T = t_way[1] - t_way[0]
    on = tau > 0
    smooth = profiles.evaluate_chain(q_way, qd_way, T, qd_cap, jnp.where(on, tau, T / 2), t - t_way[0])[:3]
    return tuple(jnp.where(on, a, b) for a, b in zip(smooth, plain, strict=True))


def _segment_state(t_way, q_way, qd_way, qd_cap, t):
    """(θ, θ̇, θ̈) of the segment profiles at times t (without a jerk limit)."""
    n_seg = t_way.shape[0] - 1
    T = t_way[1] - t_way[0]
    j = jnp.clip(jnp.floor((t - t_way[0]) / T).astype(jnp.int32), 0, n_seg - 1)
    tau = (t - t_way[j])[..., None]
    q0, v0, q1, v1 = q_way[j], qd_way[j], q_way[j + 1], qd_way[j + 1]
    seg = profiles.segment(q0, v0, q1, v1, T, jnp.broadcast_to(qd_cap, q0.shape))
    return profiles.evaluate(seg, q0, v0, q1, v1, T, jnp.broadcast_to(tau, q0.shape))


class Checks(NamedTuple):
    """Phase 5: the metrics and flags of the joint trajectory."""

    peak_qd_frac: jax.Array
    peak_qdd_frac: jax.Array
    joint_limit: jax.Array
    min_clearance: jax.Array
    min_manipulability: jax.Array
    fov_margin: jax.Array
    peak_tau_frac: jax.Array  # NaN where static.dynamics is off (not computed)
    peak_base_force_frac: jax.Array
    peak_base_torque_frac: jax.Array
    peak_base_drift: jax.Array  # rad, free-floating only (NaN free-flying): ``floating.peak_drift``


# A one-sided limit at a switching instant of the profiles: this fraction of
# Δt_int before or after it.
SWITCH_EPS = 1e-9


def dynamics_times(seg: profiles.Segment, T, substeps: int):
    """The local times (N_int, P) at which the dynamics are evaluated in each
    segment: ``substeps`` evenly spaced points, and both sides of every
    joint's two switching instants (q̈ jumps there, and so does τ) and of
    the segment's end. Between them every joint's q̈ is constant and τ
    varies smoothly with (θ, θ̇)."""
    n_seg = seg.t1.shape[0]
    e = SWITCH_EPS * T
    s = jnp.broadcast_to(jnp.arange(substeps, dtype=seg.t1.dtype) / substeps * T, (n_seg, substeps))
    sw = jnp.concatenate([seg.t1, T - seg.t3], axis=1)  # (N_int, 2N)
    return jnp.clip(
        jnp.concatenate([s, sw - e, sw + e, jnp.full((n_seg, 1), T - e, seg.t1.dtype)], 1), 0.0, T
    )


def base_motions(tl: Timeline, i0, n: int, dt):
    """The base's twists and accelerations (n, 6) at guidance rows i0 … i0+n−1,
    base axes (``dynamics`` conventions): each row's velocity and LOS
    angular velocity, the commanded (non-gravitational) acceleration u of
    its step, and ω̇ by the forward difference of the LOS rate over the
    step (the LOS attitude computed once per row). In orbit gravity
    accelerates the base and the links alike, so only u loads the arm; the
    LVLH frame's own rotation (n ~ 1e-3 rad/s) is left out."""
    last = tl.gres.u.shape[0] - 1
    rows = jnp.clip(i0 + jnp.arange(n + 1, dtype=jnp.int32), 0, last + 1)
    x = tl.gres.x[rows]
    R, w = jax.vmap(los.los_attitude)(x[:, :3], x[:, 3:])
    u = tl.gres.u[jnp.clip(rows[:-1], 0, last)]
    Rt = jnp.swapaxes(R[:-1], 1, 2)
    # A row past the last step (clipped) has no next row: its ω̇ is 0.
    dw = jnp.where((rows[1:] > rows[:-1])[:, None], (w[1:] - w[:-1]) / dt, 0.0)
    twist = jnp.concatenate(
        [jnp.einsum("nij,nj->ni", Rt, x[:-1, 3:]), jnp.einsum("nij,nj->ni", Rt, w[:-1])], 1
    )
    accel = jnp.concatenate([jnp.einsum("nij,nj->ni", Rt, u), jnp.einsum("nij,nj->ni", Rt, dw)], 1)
    return twist, accel


def smooth_dynamics_times(p: PlanParams, static: PlanStatic, T, seg: profiles.Segment):
    """Jerk-limited, the times (M,) from t_start at which the dynamics are
    evaluated: ``substeps`` points a segment, every instant s where the
    primitive's P̈ jumps (each joint's switches, each segment's start and
    end) and s + τ (the executed q̈ is continuous and piecewise linear, with
    its kinks there), and t_f."""
    tau, n = p.jerk_window, seg.t1.shape[0]
    k = jnp.arange(n, dtype=seg.t1.dtype)[:, None] * T
    sub = (k + jnp.arange(static.substeps, dtype=k.dtype)[None] / static.substeps * T).reshape(-1)
    T_seg = jnp.full((n, 1), T, k.dtype).at[-1].add(-tau)
    # P̈ jumps at every joint's switches and at the segments' ends (where the
    # next segment's first ramp begins).
    sw = (k + jnp.concatenate([seg.t1, T_seg - seg.t3, jnp.zeros_like(T_seg), T_seg], axis=1)).reshape(-1)
    return jnp.clip(jnp.concatenate([sub, sw, sw + tau, jnp.full((1,), n * T, k.dtype)]), 0.0, n * T)


def dynamic_peaks(p: PlanParams, static: PlanStatic, tl: Timeline, idx, q_way, qd_way, seg, qd_cap=None):
    """Peaks over the arm phase [t_start, t_f] of |τ_i|/τ_MAX,i and of the
    wrench the base's actuators must give to hold the base on its planned
    path and attitude (``dynamics.hold_wrench``: the guidance's thrust and
    the LOS attitude's rate change, less the arm's reaction), per body axis
    against f_MAX and the torque limit: ``(tau_frac, force_frac,
    torque_frac)``, at the times of ``dynamics_times``."""
    arm, T, dt = p.arm, tl.dt_int, p.guidance.dt
    if static.jerk:
        s = smooth_dynamics_times(p, static, T, seg)
        q, qd, qdd = profiles.evaluate_chain(q_way, qd_way, T, qd_cap, p.jerk_window, s)[:3]
        j = jnp.floor(s / dt + 1e-9).astype(jnp.int32)
    else:
        tau_loc = dynamics_times(seg, T, static.substeps)  # (N_int, P)
        q, qd, qdd = profiles.evaluate(
            jax.tree_util.tree_map(lambda x: x[:, None], seg),
            q_way[:-1, None],
            qd_way[:-1, None],
            q_way[1:, None],
            qd_way[1:, None],
            T,
            tau_loc[..., None],
        )
        k = jnp.arange(tau_loc.shape[0], dtype=tau_loc.dtype)[:, None]
        j = jnp.floor((k * T + tau_loc) / dt + 1e-9).astype(jnp.int32)  # guidance row after t_start
    # The base's motion once per guidance row of the arm phase, then gathered.
    n_rows = static.n_int * static.max_steps_int + 1
    twists, accels = base_motions(tl, idx[0], n_rows, dt)
    j = jnp.clip(j, 0, n_rows - 1)
    n_j = q_way.shape[-1]
    j = j.reshape(-1)
    q, qd, qdd = (x.reshape(-1, n_j) for x in (q, qd, qdd))
    if tl.ff_T is not None:  # free-floating: no wrench on the base, the torques of its motion
        return floating_torque_peak(p, tl, q, qd, qdd, j), jnp.nan, jnp.nan

    def at(q, qd, qdd, twist, accel):
        tau, hold = dynamics.loads(arm, p.base_mass, p.base_inertia, q, qd, qdd, twist, accel)
        return jnp.max(jnp.abs(tau) / arm.tau_max), jnp.max(jnp.abs(hold[:3])), jnp.max(jnp.abs(hold[3:]))

    tf, f, n = jax.vmap(at)(q, qd, qdd, twists[j], accels[j])
    return jnp.max(tf), jnp.max(f) / p.base_force_max, jnp.max(n) / p.base_torque_max


def floating_torque_peak(p: PlanParams, tl: Timeline, q, qd, qdd, j):
    """Peak |τ_i|/τ_MAX,i with the base free-floating (``tl.ff_*``): at each
    point the base twist of the kept momentum (``dynamics.free_floating_twist``,
    the momentum of t_start rotated into the base's axes at the nearest
    earlier guidance row j) and the base acceleration for which the base's
    wrench vanishes (the hold wrench is affine in it: one 6×6 solve)."""
    arm, m, inertia = p.arm, p.base_mass, p.base_inertia
    h_in = kept_momentum(p, tl)
    jj = jnp.clip(j, 0, tl.ff_T.shape[0] - 1)

    def at(q, qd, qdd, jr):
        A = tl.ff_T[jr, :3, :3].T  # LVLH -> base
        twist = dynamics.free_floating_twist(
            arm, m, inertia, q, qd, jnp.concatenate([A @ h_in[:3], A @ h_in[3:]])
        )

        def hold(accel):
            return dynamics.loads(arm, m, inertia, q, qd, qdd, twist, accel)[1]

        z = jnp.zeros(6, q.dtype)
        accel = -jnp.linalg.solve(jax.jacfwd(hold)(z), hold(z))
        tau = dynamics.loads(arm, m, inertia, q, qd, qdd, twist, accel)[0]
        return jnp.max(jnp.abs(tau) / arm.tau_max)

    return jnp.max(jax.vmap(at)(q, qd, qdd, jj))


def check_trajectory(p: PlanParams, static: PlanStatic, tl: Timeline, idx, q_way, qd_way, qd_cap) -> Checks:
    """Eqs. (6)–(8) exactly on every segment's profile; clearances and
    manipulability at ``substeps`` points per segment; the FoV over the
    whole timeline up to t_f."""
    arm = p.arm
    T = tl.dt_int
    v0, v1 = qd_way[:-1], qd_way[1:]
    s = jnp.arange(static.substeps, dtype=q_way.dtype) / static.substeps
    if static.jerk:  # the primitive's peaks and range bound the executed ones (module docstring)
        tau = p.jerk_window
        seg = trajectory_segments(q_way, qd_way, T, qd_cap, tau)
        q_p, T_seg = profiles.chain_primitive(q_way, qd_way, T, tau)
        vpk, apk = profiles.segment_peaks(seg, v0, v1)
        lo, hi = profiles.segment_range(seg, q_p[:-1], v0, q_p[1:], v1, T_seg[:, None])
        q_end = q_p[-1] + tau * v1[-1]  # the coast's end, at t_f
        lo = jnp.concatenate([lo, jnp.minimum(q_p[-1], q_end)[None]])
        hi = jnp.concatenate([hi, jnp.maximum(q_p[-1], q_end)[None]])
        s_sub = (jnp.arange(static.n_int, dtype=s.dtype)[:, None] + s[None]).reshape(-1) * T
        q_sub = profiles.evaluate_chain(q_way, qd_way, T, qd_cap, tau, s_sub)[0]
    else:
        seg = trajectory_segments(q_way, qd_way, T, qd_cap)
        vpk, apk = profiles.segment_peaks(seg, v0, v1)
        lo, hi = profiles.segment_range(seg, q_way[:-1], v0, q_way[1:], v1, T)
        q_sub = profiles.evaluate(
            jax.tree_util.tree_map(lambda x: x[:, None], seg),
            q_way[:-1, None],
            v0[:, None],
            q_way[1:, None],
            v1[:, None],
            T,
            (s * T)[None, :, None],
        )[0]
    joint_limit = jnp.any(lo < arm.q_min[None] - 1e-9) | jnp.any(hi > arm.q_max[None] + 1e-9)
    q_fine = jnp.concatenate([q_sub.reshape(-1, q_way.shape[-1]), q_way[-1:]])
    i_start, i_f = idx[0], idx[-1]
    i_fine = i_start + jnp.round(jnp.linspace(0.0, 1.0, q_fine.shape[0]) * (i_f - i_start)).astype(jnp.int32)

    def check_point(q, i):
        Tb, _ = base_at(tl, i)
        # The least of the two clearances as one output: each output is a
        # fusion with its own copy of the FK on XLA's CPU backend (issue 24).
        return kinematics.manipulability(arm, q), clearance_of_q_soa(p, Tb, q[:, None])[0]

    w_fine, c_fine = jax.vmap(jax.jit(check_point))(q_fine, i_fine)  # jit: see capture.capture_state
    # The end-effector touches the grasp fixture at t_f by design; the
    # clearance to the target body is that of the links (fixture stands proud).
    xs = tl.gres.x
    # fov_margin reads the boresight column only; XLA drops the rest of the frame.
    fov_all = jax.vmap(lambda r: los.fov_margin(los.los_frame(r), r, p.target_radius, p.fov))(xs[:, :3])
    drift = jnp.full((), jnp.nan, q_way.dtype)
    if tl.ff_T is not None:  # free-floating: the boresight of the attitude the base floats to
        rows, fov_ff = fov_rows(p, tl)
        fov_all = fov_all.at[rows].set(fov_ff, mode="drop")
        drift = peak_drift(tl, i_f)
    if static.dynamics:
        dyn = dynamic_peaks(p, static, tl, idx, q_way, qd_way, seg, qd_cap)
    else:
        dyn = (jnp.full((), jnp.nan, q_way.dtype),) * 3
    return Checks(
        peak_qd_frac=jnp.max(vpk / arm.qd_max[None]),
        peak_qdd_frac=jnp.max(apk / arm.qdd_max[None]),
        joint_limit=joint_limit,
        min_clearance=jnp.min(c_fine),
        min_manipulability=jnp.min(w_fine),
        fov_margin=jnp.min(jnp.where(jnp.arange(xs.shape[0]) <= i_f, fov_all, jnp.inf)),
        peak_tau_frac=dyn[0],
        peak_base_force_frac=dyn[1],
        peak_base_torque_frac=dyn[2],
        peak_base_drift=drift,
    )
