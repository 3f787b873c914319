"""The capture planner of one scenario (seed §3.2 Algorithm 1; SPEC §2.4–2.5),
as a package of its phases. One scenario, end to end, is the pure function
``plan(params, key, static)``; ``plan_batch`` is its ``vmap``.

The modules, in the order of the data flow (each imports only those above
it, and the models below the planner):

- ``params``: the inputs (``PlanParams``, ``PlanStatic``, ``Weights``) and
  the limits the plan is built in (``branch_limits``);
- ``ik``: damped-least-squares inverse kinematics (``ik_dls``);
- ``clearance``: the collision distances of the arm's links;
- ``horizon`` (phase 1, ``timeline``): the target's tumble, the station,
  the LQR/APF guidance and the LOS base pose over the whole horizon,
  everything that does not depend on the arm;
- ``floating``: the free-floating base (``chaser.mode``), integrated
  along a plan, that the plan is built on and judged on;
- ``capture`` (phase 2): the capture instant t_f, θ_f and θ̇_f, decided
  first, so that the approach can be built to reach them;
- ``sampling`` and ``costs``: NOISBPP's random draws and its
  multi-objective costs;
- ``noisbpp`` (phase 3): the waypoints on ``t_2 … t_{N_int}``, feasible by
  construction; the last segment (phase 4) is a segment like the others, to
  the capture state;
- ``knowledge``: planning on estimates, re-planning as they come
  (``plan_knowing``; SPEC §2.6);
- ``checks`` (phase 5): every failure mode of the joint trajectory, on the
  whole continuous trajectory (``joint_state`` evaluates it);
- ``outcome`` (phase 6): eqs. (1)–(4) at t_f, the failure taxonomy and the
  fixed-shape ``Outcome``.

The joint profiles between waypoints (minimum-acceleration double
integrators, exact peaks) are the model ``jaxplan.profiles``, below the
planner.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from .. import attitude, kinematics
from .._util import strong_dtypes
from ..guidance import GuidanceResult
from ..potential import safe_norm
from .capture import (
    N_TF,
    CaptureState,
    capture_arm,
    capture_rates,
    capture_state,
    refine_capture,
    resolve_capture,
)
from .checks import Checks, check_trajectory, joint_state, trajectory_segments
from .costs import LIMIT_PENALTY, SING_GUARD, SING_PENALTY, config_cost, velocity_cost
from .floating import FF_CLOSE, FF_NEWTON, FF_PASSES, drifted, drifted_tail, fov_rows
from .horizon import (
    STATION_CHUNK,
    STATION_CONE_DEG,
    STATION_STRIDE,
    Timeline,
    base_at,
    grasp_at,
    select_station,
    timeline,
    window_start,
)
from .ik import IK_NULL_GAIN, dls, ik_dls, orientation_error, pose_error
from .knowledge import (
    REPLAN_SLACK,
    Knowledge,
    Planned,
    believed,
    commit_window,
    n_draws,
    n_replans,
    relocate,
    replan_approach,
    with_slack,
)
from .noisbpp import LEAD_ANGLE, N_BLOCKS, Trace, approach, noisbpp_step
from .outcome import FAILURE_MODES, MINOR, SERIOUS, Outcome, assemble, capture_errors
from .params import CAP_SLACK, PlanParams, PlanStatic, Weights, branch_limits, profile_cap
from .sampling import step_draws

__all__ = [
    "FAILURE_MODES",
    "SERIOUS",
    "MINOR",
    "Weights",
    "PlanParams",
    "PlanStatic",
    "Outcome",
    "plan",
    "plan_with_guidance",
    "plan_trace",
    "Trace",
    "plan_batch",
    "plan_knowing",
    "REPLAN_SLACK",
    "Knowledge",
    "Planned",
    "n_replans",
    "n_draws",
    "select_station",
    "timeline",
    "capture_state",
    "capture_rates",
    "refine_capture",
    "noisbpp_step",
    "config_cost",
    "velocity_cost",
    "step_draws",
    "branch_limits",
    "check_trajectory",
    "joint_state",
    "trajectory_segments",
    "Timeline",
    "CaptureState",
    "orientation_error",
    "ik_dls",
    "Checks",
    # The planner's tuned and structural constants (the module that uses each holds it).
    "LIMIT_PENALTY",
    "N_TF",
    "IK_NULL_GAIN",
    "SING_GUARD",
    "SING_PENALTY",
    "N_BLOCKS",
    "LEAD_ANGLE",
    "STATION_STRIDE",
    "STATION_CONE_DEG",
    "STATION_CHUNK",
    "CAP_SLACK",
]


# Added to the miss of a closed plan whose floated base loses the target from
# the FoV: such a plan is flown only where every candidate does (a rank, not a
# tuned weight: any miss that is not a failure is below 1).
FOV_RANK = 1e6


def plan(p: PlanParams, key, static: PlanStatic) -> Outcome:
    """Plan and check one capture scenario (pure; never raises on physics)."""
    return plan_with_guidance(p, key, static)[0]


def plan_with_guidance(p: PlanParams, key, static: PlanStatic) -> tuple[Outcome, GuidanceResult]:
    """``plan``, also returning the ``GuidanceResult`` (the base's full path),
    and with ``static.record`` the ``Trace`` of the sample clouds.

    Under ``jit``, ``plan`` drops the long guidance history; this variant keeps
    it for the figures of a single scenario."""
    # The plan is built within the branch limits (the IK, the sampling, the
    # segments' range) and checked against the arm's own limits.
    p_check = p
    b_min, b_max = branch_limits(p)
    p = p._replace(arm=p.arm._replace(q_min=b_min, q_max=b_max))
    tl = timeline(p, static)  # 1
    cap = capture_state(p, static, tl)  # 2
    i_start = cap.i_f - static.n_int * tl.m
    idx = i_start + tl.m * jnp.arange(static.n_int + 1, dtype=jnp.int32)  # t_1 .. t_{N_int+1}
    cap, hist = approach(p, static, tl, cap, idx, key)  # 3
    qd_cap = profile_cap(p)
    if static.free_floating:  # plan on the base the plan floats it to; judge on the flown one
        cap, hist = floating_plan(p, static, tl, idx, key, cap, hist)
        tl = drifted(p, static, tl, idx, *waypoints(p, cap, hist), qd_cap)
    # 4. The last segment ends on the capture state.
    q_way, qd_way = waypoints(p, cap, hist)
    chk = check_trajectory(p_check, static, tl, idx, q_way, qd_way, qd_cap)  # 5
    out = assemble(p, tl, cap, chk, idx, q_way, qd_way, qd_cap, static.dynamics, static.jerk)  # 6
    if static.record:
        t_way = out.t_way
        return out, tl.gres, Trace(t=t_way[1:-1], ee_samples=hist[2], config_cost=hist[3], aim=hist[4])
    return out, tl.gres


def waypoints(p: PlanParams, cap: CaptureState, hist):
    """(q_way, q̇_way): the arm at rest at q0, the approach's waypoints, the capture state."""
    q_way = jnp.concatenate([p.q0[None], hist[0], cap.q[None]])
    qd_way = jnp.concatenate([jnp.zeros_like(p.q0)[None], hist[1], cap.qd[None]])
    return q_way, qd_way


def float_pass(p: PlanParams, static: PlanStatic, tl_ff: Timeline, idx, key, cap: CaptureState):
    """One pass of the free-floating plan (``floating``): on ``tl_ff``, the
    base floated along the last plan, the capture state re-solved at t_f
    (kept where the new one is not good) and the approach planned again."""
    new, good = resolve_capture(p, static, tl_ff, cap, p.q0, jnp.zeros_like(p.q0), 0, q_start=cap.q)
    cap = jax.tree_util.tree_map(lambda n, o: jnp.where(good, n, o), new, cap)
    return approach(p, static, tl_ff, cap, idx, key)


def floating_plan(p: PlanParams, static: PlanStatic, tl: Timeline, idx, key, cap: CaptureState, hist):
    """The free-floating plan (``floating``) from the free-flying one (cap,
    hist): ``FF_PASSES`` times, the approach planned again on the base the
    last plan floats it to (``float_pass``); each plan, the free-flying one
    included, closed on its own floated base (``closed``); the plan whose
    capture state misses its floated grasp frame least is kept, among those
    whose floated base keeps the target in the sensor's view if any does.

    A re-planned approach turns the base differently from the plan it was
    planned on (the greedy choice of samples is not continuous in the
    base), so the passes alone do not converge; closing re-solves only the
    last segment, which barely moves the base's path."""
    best = closed(p, static, tl, idx, cap, hist)  # (cap, hist, miss, ff_T, ff_xb)

    def one(_, c):
        best, cur = c
        tl_ff = tl._replace(ff_i0=idx[0], ff_T=cur[3], ff_xb=cur[4])
        new = closed(p, static, tl, idx, *float_pass(p, static, tl_ff, idx, key, cur[0]))
        take = new[2] < best[2]
        return jax.tree_util.tree_map(lambda n, o: jnp.where(take, n, o), new, best), new

    best, _ = jax.lax.fori_loop(0, FF_PASSES, one, (best, best))
    return best[:2]


def floated_newton(
    p: PlanParams, static: PlanStatic, tl_c: Timeline, idx, cap: CaptureState, hist, qd_cap, steps
):
    """The capture configuration by ``steps`` Newton steps on the grasp-pose
    error at t_f with the base floated along the last segment to that very
    configuration (``drifted_tail``; the capture rates held at ``cap.qd``):
    the Jacobian of that composite map by ``jax.jacfwd``, the step by damped
    least squares, at most 0.2 rad, inside the capture IK's limits, taken
    only where it lowers the error (the damping then divided by 3, else
    multiplied by 4: Levenberg-Marquardt). Where the base is light, the
    arm's change of configuration turns the base back by a comparable
    angle, and the fixed point of ``closed``'s passes (solve on the last
    base, float again) contracts slowly."""
    gr = grasp_at(p, tl_c, cap.i_f)
    lim = capture_arm(p)

    def err(q_f):
        tl_n = drifted_tail(p, static, tl_c, idx, *waypoints(p, cap._replace(q=q_f), hist), qd_cap)
        return pose_error(kinematics.forward(p.arm, base_at(tl_n, cap.i_f)[0], q_f), gr.T)

    def step(_, c):  # Levenberg-Marquardt: a step that does not lower the error is not taken
        q, e, lam = c
        dq = -dls(jax.jacfwd(err)(q), e, lam)
        dq = dq * jnp.minimum(1.0, 0.2 / jnp.maximum(jnp.max(jnp.abs(dq)), 1e-300))
        q_c = jnp.clip(q + dq, lim.q_min, lim.q_max)
        e_c = err(q_c)
        better = safe_norm(e_c) < safe_norm(e)
        return jnp.where(better, q_c, q), jnp.where(better, e_c, e), jnp.where(better, lam / 3.0, lam * 4.0)

    return jax.lax.fori_loop(0, steps, step, (cap.q, err(cap.q), p.ik_damping))[0]


def closed(p: PlanParams, static: PlanStatic, tl: Timeline, idx, cap: CaptureState, hist):
    """(cap, hist, miss, ff_T, ff_xb): the plan closed on its own floated
    base, and that base. The base floated along the plan (``drifted``),
    then ``FF_CLOSE`` times: the capture state re-solved on it from the
    last waypoint (kept where it is good: converged, reachable in the last
    segment, within the rate limits, clear) and the last segment floated
    again (``drifted_tail``). With ``FF_NEWTON`` > 0 (0 by default) each
    pass first takes that many Newton steps on the configuration for the
    base floated to it (``floated_newton``), and the re-solve starts from
    their result on that base. ``miss``: the largest of the capture errors
    (eqs. 1–4) on that base over their tolerances, plus ``FOV_RANK`` where
    that base loses the target from the FoV before t_f."""
    qd_cap = profile_cap(p)
    tl_ff = drifted(p, static, tl, idx, *waypoints(p, cap, hist), qd_cap)
    if static.n_int >= 2:
        k = jnp.asarray(static.n_int - 1, p.q0.dtype)

        def close(_, c):
            cap, ff_T, ff_xb = c
            tl_c = tl_ff._replace(ff_T=ff_T, ff_xb=ff_xb)
            q_s = cap.q
            if FF_NEWTON:  # the configuration for the base it floats to, then re-solved there
                q_s = floated_newton(p, static, tl_c, idx, cap, hist, qd_cap, FF_NEWTON)
                tl_c = drifted_tail(p, static, tl_c, idx, *waypoints(p, cap._replace(q=q_s), hist), qd_cap)
            new, good = resolve_capture(p, static, tl_c, cap, hist[0][-1], hist[1][-1], k, q_start=q_s)
            cap = jax.tree_util.tree_map(lambda n, o: jnp.where(good, n, o), new, cap)
            tl_c = drifted_tail(p, static, tl_c, idx, *waypoints(p, cap, hist), qd_cap)
            return cap, tl_c.ff_T, tl_c.ff_xb

        cap, ff_T, ff_xb = jax.lax.fori_loop(0, FF_CLOSE, close, (cap, tl_ff.ff_T, tl_ff.ff_xb))
        tl_ff = tl_ff._replace(ff_T=ff_T, ff_xb=ff_xb)
    e = capture_errors(p, tl_ff, cap)
    miss = jnp.max(
        jnp.stack(
            [e.pos / p.tol_position, e.att / p.tol_attitude, e.vel / p.tol_velocity, e.rate / p.tol_rate]
        )
    )
    miss = jnp.where(jnp.isfinite(miss), miss, jnp.inf)
    # A plan whose floated base loses the target from the sensor's view before
    # t_f (the FoV check, on the same rows) ranks after every plan that keeps
    # it, whatever their misses: FOV_LOST is serious, and no closing fixes it.
    rows, fov = fov_rows(p, tl_ff)
    lost = jnp.any((rows <= cap.i_f) & (fov < 0.0))
    return cap, hist, miss + jnp.where(lost, FOV_RANK, 0.0), tl_ff.ff_T, tl_ff.ff_xb


def plan_knowing(p: PlanParams, kn: Knowledge, key, static: PlanStatic) -> tuple[Outcome, Planned]:
    """Plan one scenario on the chaser's estimates ``kn`` and judge it on the
    truth ``p`` (SPEC §2.6; ``knowledge``): the ``Outcome`` of the flown
    trajectory against the true target (eqs. 1–4, every check), and what
    the plan believed (``Planned``: the errors against the last estimate's
    grasp frame, and the re-plans). With ``static.replan_steps`` = 0, one
    plan at t_start on the first estimate."""
    p_check = p
    b_min, b_max = branch_limits(p)
    p = p._replace(arm=p.arm._replace(q_min=b_min, q_max=b_max))
    p_est = believed(p, kn)
    tl = timeline(p_est, static)  # 1, as believed: the station, the window
    n_total = static.grid.n_steps
    tq, tw = attitude.propagate(p.inertia, p.tq0, p.omega0, p.guidance.dt, n_total)
    tl_true = tl._replace(tq=tq, tw=tw)  # the base is the chaser's own: known
    if static.replan_steps > 0:  # the station and t_f chosen on the estimates as they come
        tl = relocate(p_est, static, tl, tl_true, kn.d_att[-1], kn.d_rate[-1])
        tl_true = tl._replace(tq=tq, tw=tw)
        i_lo = window_start(p, static, tl.i_arrival, tl.m)
        tl_c = commit_window(p_est, static, tl, tl_true, i_lo, kn.d_att[0], kn.d_rate[0])
        cap = capture_state(with_slack(p_est), static, tl_c, first_feasible=True)  # 2
    else:
        cap = capture_state(p_est, static, tl)  # 2, on the first estimate
    i_start = cap.i_f - static.n_int * tl.m
    idx = i_start + tl.m * jnp.arange(static.n_int + 1, dtype=jnp.int32)
    if static.replan_steps > 0:
        cap, hist, tl_last, kept = replan_approach(p_est, static, tl, tl_true, cap, idx, key, kn)  # 3
    else:
        (cap, hist), tl_last, kept = approach(p_est, static, tl, cap, idx, key), tl, jnp.zeros((), jnp.int32)
    q_way, qd_way = waypoints(p, cap, hist)
    qd_cap = profile_cap(p)
    chk = check_trajectory(p_check, static, tl_true, idx, q_way, qd_way, qd_cap)  # 5, on the truth
    out = assemble(
        p, tl_true, cap, chk, idx, q_way, qd_way, qd_cap, static.dynamics, static.jerk
    )  # 6, on the truth
    err = capture_errors(p_est, tl_last, cap)
    planned = Planned(
        pos_error=err.pos,
        att_error_deg=jnp.rad2deg(err.att),
        vel_error=err.vel,
        rate_error_deg_s=jnp.rad2deg(err.rate),
        replans=jnp.asarray(n_replans(static), jnp.int32),
        replans_kept=kept,
    )
    return out, planned


def plan_trace(p: PlanParams, key, static: PlanStatic):
    """``plan_with_guidance`` that also returns the ``Trace`` of the sample
    clouds (for notebooks and figures; same waypoints as ``plan``)."""
    return plan_with_guidance(p, key, static._replace(record=True))


_plan_batch = jax.jit(jax.vmap(plan, in_axes=(0, 0, None)), static_argnums=2)


def plan_batch(p: PlanParams, keys, static: PlanStatic) -> Outcome:
    """``vmap(plan)`` over a leading scenario axis (params and keys); one
    compiled program per ``static``."""
    return _plan_batch(strong_dtypes(p), keys, static)
