"""Planning on estimates (SPEC §2.6): the planner sees only what the chaser
believes about the target, re-plans as fresh estimates come, and is judged
(``outcome``) on the truth.

What the chaser believes (``Knowledge``): a first estimate of the target's
state at t = 0 (attitude and body rate) and of its inertia and grasp fixture
position, drawn once per scenario (``jaxplan.knowledge``); the planner's
timeline (``horizon.timeline``: the station, the capture window, the
capture state) is built from it, propagated with the estimated inertia. The
truth propagates the target and judges the capture.

Re-planning (``PlanStatic.replan_steps`` = L > 0): at every L·Δt_int of the
arm phase, from the waypoint (θ, θ̇) the arm has reached, the chaser gets a
fresh estimate of the target's *current* state, the true state there with
errors drawn anew (``Knowledge.d_att``, ``d_rate``; the inertia and the
fixture stay the first estimate's, they are biases), propagates it with the
estimated inertia over the rest of the arm phase (``refresh``), and
re-solves the capture state at the same t_f (``replan_capture``). The
NOISBPP steps after it aim at the new estimate, and their reachability
tests are those of the new capture state, so the plan stays feasible from
where the arm is, with no jump in θ or θ̇. NOISBPP is greedy: a plan made
at t_j and flown for L steps is exactly those L steps, so the flown
trajectory is one sequence of waypoints on the same grid (``joint_state``
evaluates it as before), and a re-plan costs one estimate propagation and
two IK solves, not a new approach.

Before the arm phase, in facing mode, the station chosen on the first
estimate is a provisional hold point: on arriving there the chaser gets a
fresh estimate, chooses the station again on it and flies there
(``relocate``).

Choices (written down in docs/uncertainty.md): t_f stays the first plan's
(moving it would move the waypoint grid); the re-plans take the place of
``noisbpp.approach``'s capture refinements (there is one at each re-plan);
a new capture state that is not reachable from the arm's state is refused
and the previous one kept (counted in ``Planned.replans_kept``).
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp

from .. import attitude, guidance, profiles
from ..potential import keep_out_h
from .capture import N_TF, CaptureState, resolve_capture
from .horizon import Timeline, facing_station
from .noisbpp import masked_step, noisbpp_step
from .params import PlanParams, PlanStatic, plan_limits, primitive_goal

REPLAN_SLACK = 0.1  # re-planning: the approach is built this fraction inside the rate and acceleration limits
SLACK_RUNGS = (
    5  # re-planning: rungs of the slack, REPLAN_SLACK down to 0 (a re-plan steps down as few as it needs)
)


def with_slack(p: PlanParams, s=REPLAN_SLACK) -> PlanParams:
    """The scenario with the limits the re-planned approach is first built
    in: ``REPLAN_SLACK`` below those a re-plan's capture state may use
    (the capture instant is committed to within them). The greedy approach
    sits on the edge of whatever limits it is built in (its costs pull its
    rates down until the reachability test binds); built for the full
    limits, a new capture state a few mrad further was out of reach in most
    late re-plans, and the old one kept (measured: docs/uncertainty.md).
    The slack leaves, at R = t_f − t_k, about REPLAN_SLACK·θ̇_MAX·R of
    reach; ``replan_approach`` steps it down a rung at a time
    (``SLACK_RUNGS``) as the re-plans need it; ``s``: another slack."""
    return p._replace(limit_margin=p.limit_margin * (1.0 - s))


class Knowledge(NamedTuple):
    """What the chaser believes about the target (one scenario)."""

    tq0: jax.Array  # (4,) estimated attitude at t = 0 (LVLH -> body)
    omega0: jax.Array  # (3,) estimated body rate at t = 0, rad/s
    inertia: jax.Array  # (3, 3) estimated inertia, kg m² (a bias)
    grasp_p: jax.Array  # (3,) estimated fixture position, body axes, m (a bias)
    # (3 + n_re, 3) each: the errors of the estimate t_f is chosen on, of the
    # one at t_start, of each re-plan's and (last row) of the one the station
    # is re-chosen on (attitude: rotation vectors in body axes, rad; rate: rad/s)
    d_att: jax.Array
    d_rate: jax.Array


class Planned(NamedTuple):
    """What the plan believed at t_f, and what re-planning did."""

    pos_error: jax.Array  # m, eq. (1) against the last estimate's grasp frame
    att_error_deg: jax.Array  # deg, eq. (2)
    vel_error: jax.Array  # m/s, eq. (3)
    rate_error_deg_s: jax.Array  # deg/s, eq. (4)
    replans: jax.Array  # () int32, re-plans made
    replans_kept: jax.Array  # () int32, of which the new capture state was refused (the previous one kept)


def n_replans(static: PlanStatic) -> int:
    """Re-plans over the arm phase: at t_start + j·L·Δt_int, before t_f."""
    L = static.replan_steps
    return -(-static.n_int // L) - 1 if L > 0 else 0


def n_draws(static: PlanStatic) -> int:
    """Rows of ``Knowledge.d_att`` and ``d_rate``: the estimate t_f is
    chosen on (row 0), the one at t_start (row 1), one per re-plan, and
    the one the station is re-chosen on (the last row, ``relocate``)."""
    return n_replans(static) + 3


def believed(p: PlanParams, kn: Knowledge) -> PlanParams:
    """The scenario as the chaser believes it: its first estimate in place of
    the target's truth."""
    return p._replace(tq0=kn.tq0, omega0=kn.omega0, inertia=kn.inertia, grasp_p=kn.grasp_p)


def predicted(p_est: PlanParams, tl_true: Timeline, i, d_att, d_rate, n: int):
    """A fresh estimate at guidance row ``i`` (the true state there, its
    attitude rotated by ``d_att`` in body axes, its rate off by ``d_rate``),
    propagated with the estimated inertia over ``n`` guidance steps:
    ``(tq, tw)``, n + 1 rows each."""
    q_hat = attitude.compose(attitude.rotation_quat(d_att), tl_true.tq[i])
    return attitude.propagate(p_est.inertia, q_hat, tl_true.tw[i] + d_rate, p_est.guidance.dt, n)


def refresh(p_est: PlanParams, static: PlanStatic, tl: Timeline, tl_true: Timeline, i, d_att, d_rate):
    """The timeline with a fresh estimate from guidance row ``i`` on: the true
    state there, its attitude rotated by ``d_att`` (body axes) and its rate
    off by ``d_rate``, propagated with the estimated inertia over the arm
    phase (N_int·Δt_int). ``tl``'s rows must extend that far past ``i``
    (``replan_approach`` pads them)."""
    n = static.n_int * static.max_steps_int
    i = jnp.clip(i, 0, tl_true.tq.shape[0] - 1)
    tq, tw = predicted(p_est, tl_true, i, d_att, d_rate, n)
    return (
        jax.lax.dynamic_update_slice(tl.tq, tq, (i, jnp.zeros_like(i))),
        jax.lax.dynamic_update_slice(tl.tw, tw, (i, jnp.zeros_like(i))),
    )


def relocate(
    p_est: PlanParams, static: PlanStatic, tl: Timeline, tl_true: Timeline, d_att, d_rate
) -> Timeline:
    """The station re-chosen on arrival: the chaser first flies to the station
    chosen on its first estimate (``tl``, facing mode), gets there a fresh
    estimate of the target's state (the true one with the errors ``d_att``,
    ``d_rate``), predicts the tumble from it with the estimated inertia,
    chooses the station again (``horizon.facing_station``) and flies to it
    (a second LQR/APF approach from where the base is, ``guidance.simulate``).
    Returns the timeline with the base's path spliced at that arrival, the
    new station and its arrival; the target rows are ``tl``'s.

    The first estimate is of the state at t = 0, 200 to 700 s before the
    window: with the inertia 5% off, the fixture's path predicted that far
    ahead is wrong, and the station faced where the fixture did not go
    (docs/uncertainty.md: with the station chosen on the truth instead,
    re-planned campaigns gained a further 4 points). The window the new
    station is counted over is the one an arrival *at the provisional
    arrival* leads to: the transfer's own duration (about 100 s at the
    median, not known before the station is) is left out of it, as the
    first pass's arrival stands in for the real one in ``timeline``. In
    "fixed" mode, or where the base never reaches the provisional station
    or would not reach the new one within ``guidance.t_max``, ``tl`` is
    returned unchanged (the base holds the provisional station)."""
    g = p_est.guidance
    grid = static.grid
    n = grid.n_steps
    gr1 = tl.gres

    def moved():
        i_a = jnp.minimum(gr1.i_arrival, n)
        tq_a, _ = predicted(
            p_est, tl_true, i_a, d_att, d_rate, n
        )  # the tumble from the estimate at the arrival
        station = facing_station(p_est, static, tq_a, jnp.zeros_like(i_a), tl.m)  # rows of tq_a
        x_a = gr1.x[i_a]
        gr2 = guidance.simulate(g._replace(r0=x_a[:3], v0=x_a[3:], station=station), grid)

        def splice(a, b):  # a's rows up to i_a, then b's (b's row 0 is a's row i_a)
            ab = jnp.concatenate([a, b])
            return jax.lax.dynamic_update_slice(ab, b, (i_a, jnp.zeros_like(i_a)))[: a.shape[0]]

        x, u = splice(gr1.x, gr2.x), splice(gr1.u, gr2.u)
        i_arr = i_a + gr2.i_arrival
        t_arr = i_arr * g.dt
        use = gr1.arrived & gr2.arrived & (i_arr <= n) & (t_arr <= p_est.t_max)
        n1, n2 = jnp.maximum(i_a, 1), jnp.maximum(gr2.i_arrival, 1)
        gres = guidance.GuidanceResult(
            t=gr1.t,
            x=x,
            u=u,
            arrived=use,
            i_arrival=i_arr,
            t_arrival=t_arr,
            delta_v=gr1.delta_v + gr2.delta_v,
            delta_v_l2=gr1.delta_v_l2 + gr2.delta_v_l2,
            min_keep_out_h=jnp.min(jax.vmap(lambda r: keep_out_h(r, g.keep_out))(x[:, :3])),
            saturation_frac=(gr1.saturation_frac * n1 + gr2.saturation_frac * n2) / (n1 + n2),
        )
        new = tl._replace(station=station, gres=gres, i_arrival=i_arr)
        return jax.tree_util.tree_map(lambda a, b: jnp.where(use, a, b), new, tl)

    # A cond, as in ``timeline``: in "fixed" mode nothing of it is computed.
    return jax.lax.cond(p_est.face_grasp, moved, lambda: tl)


def commit_window(
    p_est: PlanParams, static: PlanStatic, tl: Timeline, tl_true: Timeline, i_lo, d_att, d_rate
):
    """The capture window as the chaser sees it when it decides, part by
    part, in time order: for each of ``capture.capture_state``'s ``N_TF``
    parts of the window, the estimate at the part's first instant −
    N_int·Δt_int (when the arm would have to start for it; the true state
    there with the errors ``d_att``, ``d_rate``), predicted over the part
    with the estimated inertia. ``capture_state(..., first_feasible=True)``
    then commits to the first part whose best instant is feasible, so that
    each decision uses only the estimate available when it is made. (A
    choice of t_f on the first estimate, 700 s ahead, is wrong by the
    whole tumble phase once the inertia is 5% off: the fixture faced away
    at the t_f chosen.) Returns the timeline with the predictions on the
    window's rows. Δt_int is static, so the arm phase is N_int·max_steps_int
    guidance steps."""
    n = static.n_int * static.max_steps_int
    K = min(N_TF, static.n_window)
    Lp = -(-static.n_window // K)
    n_top = tl_true.tq.shape[0] - 1
    starts = i_lo + Lp * jnp.arange(K, dtype=jnp.int32)

    def predict(i):
        tq, tw = predicted(p_est, tl_true, jnp.clip(i - n, 0, n_top), d_att, d_rate, n + Lp - 1)
        return tq[n:], tw[n:]

    q_p, w_p = jax.vmap(predict)(starts)
    rows = (starts[:, None] + jnp.arange(Lp, dtype=jnp.int32)[None]).reshape(-1)
    tq = tl.tq.at[rows].set(q_p.reshape(-1, 4), mode="drop")
    tw = tl.tw.at[rows].set(w_p.reshape(-1, 3), mode="drop")
    return tl._replace(tq=tq, tw=tw)


def replan_capture(p_est: PlanParams, static: PlanStatic, tl: Timeline, cap: CaptureState, q, qd, k):
    """The capture state at the same t_f for a fresh estimate (``tl``), from
    the waypoint (q, q̇) at t_k: the IK started from the waypoint (as
    ``capture.refine_capture``: the configuration the approach leads to),
    or else from the previous capture configuration (the least change of
    plan); if neither is good (reachable, within the limits, clear), the
    previous state is kept. Returns (state, good)."""
    a, good_a = resolve_capture(p_est, static, tl, cap, q, qd, k, q_start=cap.q)
    b, good_b = resolve_capture(p_est, static, tl, cap, q, qd, k)

    def pick(x, y, z):
        return jnp.where(good_b, x, jnp.where(good_a, y, z))

    return jax.tree_util.tree_map(pick, b, a, cap), good_a | good_b


def replan_approach(p_est, static: PlanStatic, tl: Timeline, tl_true: Timeline, cap, idx, key, kn):
    """``noisbpp.approach`` with a re-plan every L = ``static.replan_steps``
    steps: blocks of L NOISBPP steps, each opened by a fresh estimate
    (``refresh``; block 0's at t_start, the one the capture instant was
    chosen on, ``commit_window``) and, but the first, by a re-solved
    capture state (``replan_capture``). The steps are k = 2 .. N_int+1, the last a
    placeholder that moves nothing, so that a re-plan can open the last
    segment. Returns ``(cap, hist, tl_last, kept)``: the final capture
    state, the waypoints (N_int-1, ...), the timeline of the last estimate
    and the number of re-plans whose new capture state was refused."""
    L, n_int = static.replan_steps, static.n_int
    slacks = REPLAN_SLACK * (1.0 - jnp.arange(SLACK_RUNGS, dtype=p_est.q0.dtype) / SLACK_RUNGS)
    n_pad = n_int * static.max_steps_int + 1

    def pad(x):
        return jnp.concatenate([x, jnp.repeat(x[-1:], n_pad, axis=0)])

    n_steps = n_int  # steps 1 .. N_int-1 and the placeholder
    B = -(-n_steps // L)
    ks = jnp.arange(1, n_steps + 1, dtype=p_est.q0.dtype)
    keys = jax.random.split(key, n_int - 1)  # the keys of ``approach``'s steps
    keys = jnp.concatenate([keys, keys[-1:]])
    rows = idx[1:]

    def blocks(x):
        x = jnp.concatenate([x, jnp.repeat(x[-1:], B * L - n_steps, axis=0)])
        return x.reshape((B, L) + x.shape[1:])

    valid = (jnp.arange(B * L) < n_int - 1).reshape(B, L)

    def block(state, xb):
        carry, cap, tq, tw, kept = state
        ks_b, rows_b, keys_b, valid_b, da, dr = xb
        j = (ks_b[0] - 1).astype(jnp.int32)  # the waypoint the arm has reached, t_j
        # A fresh estimate at t_j (block 0: at t_start).
        tq, tw = refresh(p_est, static, tl._replace(tq=tq, tw=tw), tl_true, idx[j], da, dr)
        tl_b = tl._replace(tq=tq, tw=tw)
        cap, good = replan_capture(p_est, static, tl_b, cap, carry[0], carry[1], ks_b[0] - 1)
        kept = kept + (~good).astype(jnp.int32)
        # Built with the largest slack of the ladder (REPLAN_SLACK down to 0
        # in ``SLACK_RUNGS`` rungs) within which the capture state can still
        # be reached: the reachability tests of the steps must hold for it.
        # The greedy approach sits on the edge of the limits it is built in,
        # so a re-plan that needs a little more than the slack steps down
        # one rung, and keeps the rest as reach for the next re-plans.
        q_g, R = primitive_goal(p_est, static, cap.q, cap.qd, (n_int - ks_b[0] + 1) * tl.dt_int)

        def fits(s):  # ``reachable`` also holds both rates within the limits
            v_s, a_s = plan_limits(with_slack(p_est, s))
            return jnp.all(profiles.reachable(q_g - carry[0], carry[1], cap.qd, R, v_s, a_s))

        fit = jax.vmap(fits)(slacks)
        p_plan = with_slack(p_est, jnp.where(jnp.any(fit), slacks[jnp.argmax(fit)], 0.0))

        def inner(c, x):
            return masked_step(lambda c, xk: noisbpp_step(p_plan, static, tl_b, cap, c, xk), static, c, x)

        carry, h = jax.lax.scan(inner, carry, (ks_b, rows_b, keys_b, valid_b))
        return (carry, cap, tq, tw, kept), h

    xs_b = (blocks(ks), blocks(rows), blocks(keys), valid, kn.d_att[1:-1], kn.d_rate[1:-1])
    init = ((p_est.q0, jnp.zeros_like(p_est.q0)), cap, pad(tl.tq), pad(tl.tw), jnp.zeros((), jnp.int32))
    (_, cap, tq, tw, kept), h = jax.lax.scan(block, init, xs_b)
    hist = jax.tree_util.tree_map(lambda x: x.reshape((B * L,) + x.shape[2:])[: n_int - 1], h)
    return cap, hist, tl._replace(tq=tq, tw=tw), kept
