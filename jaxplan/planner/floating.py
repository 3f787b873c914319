"""The free-floating mode (``chaser.mode: free-floating``; issue 23): over
the arm phase the base's attitude control and thrusters are off, and the
base moves by conservation of the system's momentum as the arm moves
(``dynamics.free_floating``: the generalised-Jacobian relation of Umetani &
Yoshida, Wilde et al. 2018).

``drifted`` integrates the base along a joint trajectory and returns the
timeline with that base over the arm phase (``Timeline.ff_*``): every
reader of the base (``horizon.base_at``: the capture IK, the NOISBPP aims,
the clearances, eqs. 1–4 at t_f; the FoV check) then sees the floating
base. The planner (``planner.floating_plan``) plans, integrates the base
along the plan, re-solves the capture state on the base it floats to and
plans the approach again on that base, ``FF_PASSES`` times; each plan is
closed on its own floated base (the capture state re-solved from the last
waypoint, ``FF_CLOSE`` times) and the one that misses least is flown; the
flown trajectory is then judged on the base integrated along it (the
truth of the model).

The base starts the arm phase in the state guidance leaves it in at t_start
(the LOS pose, its velocity and LOS rate): the momentum of that state is
kept. Over the arm phase the base is integrated without gravity gradient,
CW coupling or LVLH rotation (two minutes at n ≈ 1e-3 rad/s; ``dynamics``).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from .. import attitude, dynamics, los
from .horizon import Timeline, base_at
from .params import PlanParams, PlanStatic

# Plan → float the base → re-solve the capture and re-plan on it, this many
# times (issue 23), each plan then closed and the best flown: with 2 the best
# of 3 closed plans captured 91.0% of the first 200 scenarios of
# campaigns/envisat-free-floating-heavy.yaml, with 4 the best of 5 97.5%.
FF_PASSES = 4
# Each plan closed: float the base along it → re-solve the capture from the
# last waypoint, this many times (a contraction where the base is heavy).
FF_CLOSE = 3
# Newton steps per closing pass on the capture configuration, the base
# floated along the last segment to it (``planner.closed``): the fixed-point
# passes alone contract slowly where the base is light. 0: none. Read, like
# FF_CLOSE, from the planner package's namespace when ``closed`` is traced:
# set ``planner.FF_NEWTON`` (benchmarks/floating_shaped.py, floating_closing.py).
FF_NEWTON = 0


def drifted(p: PlanParams, static: PlanStatic, tl: Timeline, idx, q_way, qd_way, qd_cap) -> Timeline:
    """``tl`` with the base free-floating over the arm phase (the guidance rows
    idx[0] … idx[-1]) along the joint trajectory (``q_way``, ``qd_way``;
    the bang-bang profiles), from the base state guidance holds at t_start."""
    dt = p.guidance.dt
    Tb0, xb0 = base_at(tl._replace(ff_T=None, ff_xb=None, ff_i0=None), idx[0])
    R0 = Tb0[:3, :3]
    quat0 = attitude.quat_from_dcm(R0.T)
    twist0 = jnp.concatenate([R0.T @ xb0[:3], R0.T @ xb0[3:]])
    m = static.max_steps_int  # guidance rows per Δt_int (static: Δt_int and dt are)
    at = dt * jnp.arange(1, m + 1, dtype=q_way.dtype)
    t_way = idx.astype(q_way.dtype) * dt
    ff = dynamics.free_floating(
        p.arm, p.base_mass, p.base_inertia, t_way, q_way, qd_way, qd_cap, Tb0[:3, 3], quat0, twist0, at=at
    )
    K = q_way.shape[0] - 1
    rows = jnp.arange(K)[:, None]
    quat = jnp.concatenate([quat0[None], ff.quat[rows, ff.at].reshape(-1, 4)])
    r = jnp.concatenate([Tb0[:3, 3][None], ff.r[rows, ff.at].reshape(-1, 3)])
    tw = jnp.concatenate([twist0[None], ff.twist[rows, ff.at].reshape(-1, 6)])
    T, xb = _rows(quat, r, tw)
    return tl._replace(ff_i0=idx[0], ff_T=T, ff_xb=xb)


def drifted_tail(p: PlanParams, static: PlanStatic, tl_ff: Timeline, idx, q_way, qd_way, qd_cap) -> Timeline:
    """``tl_ff`` (the base floated along a plan, ``drifted``) with only its
    last segment floated again, along a plan (``q_way``, ``qd_way``) whose
    waypoints before the last are those ``tl_ff`` was floated along: from
    the base state ``tl_ff`` holds at the last waypoint, whose momentum is
    the system's (kept). A changed capture state changes only that segment."""
    dt = p.guidance.dt
    m = static.max_steps_int
    j0 = (q_way.shape[0] - 2) * m  # the row of the last waypoint (drifted's layout)
    T0, xb0 = tl_ff.ff_T[j0], tl_ff.ff_xb[j0]
    R0 = T0[:3, :3]
    quat0 = attitude.quat_from_dcm(R0.T)
    twist0 = jnp.concatenate([R0.T @ xb0[:3], R0.T @ xb0[3:]])
    at = dt * jnp.arange(1, m + 1, dtype=q_way.dtype)
    t_way = idx[-2:].astype(q_way.dtype) * dt
    ff = dynamics.free_floating(
        p.arm,
        p.base_mass,
        p.base_inertia,
        t_way,
        q_way[-2:],
        qd_way[-2:],
        qd_cap,
        T0[:3, 3],
        quat0,
        twist0,
        at=at,
    )
    T, xb = _rows(ff.quat[0, ff.at[0]], ff.r[0, ff.at[0]], ff.twist[0, ff.at[0]])
    return tl_ff._replace(ff_T=tl_ff.ff_T.at[j0 + 1 :].set(T), ff_xb=tl_ff.ff_xb.at[j0 + 1 :].set(xb))


def _rows(quat, r, tw):
    """Base transforms (n, 4, 4) and LVLH twists (n, 6) from the attitude
    (inertial -> base), the position and the base-axes twist."""
    R = jnp.swapaxes(jax.vmap(attitude.dcm)(quat), 1, 2)  # base -> LVLH
    T = jnp.broadcast_to(jnp.eye(4, dtype=r.dtype), R.shape[:1] + (4, 4))
    T = T.at[:, :3, :3].set(R).at[:, :3, 3].set(r)
    xb = jnp.concatenate([jnp.einsum("nij,nj->ni", R, tw[:, :3]), jnp.einsum("nij,nj->ni", R, tw[:, 3:])], 1)
    return T, xb


def kept_momentum(p: PlanParams, tl: Timeline):
    """The system's momentum over the arm phase, LVLH axes: (P, L) (6,), the
    linear momentum and the angular momentum about the system's centre of
    mass of t_start's state (the arm at rest at q0 on the base state
    guidance leaves, ``tl.ff_*``'s first row), which the floating base
    keeps (module docstring: no external force or torque over the phase)."""
    R0 = tl.ff_T[0, :3, :3]
    xb0 = tl.ff_xb[0]
    twist0 = jnp.concatenate([R0.T @ xb0[:3], R0.T @ xb0[3:]])
    P0, L0, _ = dynamics.momentum(p.arm, p.base_mass, p.base_inertia, p.q0, jnp.zeros_like(p.q0), twist0)
    return jnp.concatenate([R0 @ P0, R0 @ L0])


def fov_rows(p: PlanParams, tl: Timeline):
    """(rows, margins): the guidance rows of the floating base (``tl.ff_*``)
    and the FoV margin (rad, ``los.fov_margin``) of the boresight of the
    attitude the base floats to at each; the one reading of the floated
    FoV, for the ranking of closed plans and for the check."""
    fov = jax.vmap(lambda T: los.fov_margin(T[:3, :3], T[:3, 3], p.target_radius, p.fov))(tl.ff_T)
    return tl.ff_i0 + jnp.arange(tl.ff_T.shape[0], dtype=jnp.int32), fov


def peak_drift(tl: Timeline, i_f):
    """The largest angle (rad) between the floating base's attitude and the
    LOS attitude guidance would hold, over the arm phase up to row i_f."""
    held = tl._replace(ff_T=None, ff_xb=None, ff_i0=None)
    rows = tl.ff_i0 + jnp.arange(tl.ff_T.shape[0], dtype=jnp.int32)

    def angle(i, T):
        D = base_at(held, i)[0][:3, :3].T @ T[:3, :3]
        # atan2(sin, cos) of the rotation angle: well conditioned near 0.
        s = 0.5 * jnp.linalg.norm(jnp.stack([D[2, 1] - D[1, 2], D[0, 2] - D[2, 0], D[1, 0] - D[0, 1]]))
        return jnp.arctan2(s, 0.5 * (jnp.trace(D) - 1.0))

    ang = jax.vmap(angle)(rows, tl.ff_T)
    return jnp.max(jnp.where(rows <= i_f, ang, 0.0))
