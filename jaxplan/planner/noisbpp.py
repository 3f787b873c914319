"""Phase 3, NOISBPP (seed §3.2, Algorithm 1; SPEC §2.4): the waypoints
(θ_k, θ̇_k) on ``t_2 … t_{N_int}``, one ``noisbpp_step`` each, in the blocks
of ``approach``, which re-solves the capture state from the waypoint reached
at the start of every block but the first (``capture.refine_capture``).

A step, in the seed's order:

1. the sampling box (``config_box``): the configurations reachable over
   Δt_int at ±θ̈_MAX (eq. 8) within the joint limits (eq. 6), narrowed to
   those from which the capture state can still be reached in t_f − t_k;
2. N_S configurations drawn there and scored (``costs.config_cost``), the
   best kept (``choose_configuration``);
3. N_S velocities drawn in the exact interval that keeps the segment and
   the rest of the way within eq. (7) and the limits, scored
   (``costs.velocity_cost``), the best kept (``choose_velocity``).

Feasible by construction. A sample (θ_k, θ̇_k) at t_k is kept only if the
segment from the previous waypoint reaches it within the limits *and* the
capture state (θ_f, θ̇_f) can still be reached from it in t_f − t_k
(per joint, the fixed-time double-integrator test in closed form,
``profiles.rate_interval``). Row 0 of every cloud is the state at t_k of the
minimum-acceleration profile from the previous waypoint straight to the
capture state, which passes both tests whenever the previous waypoint did;
so once the capture state is reachable from the arm at rest at t_start,
every waypoint is, and the whole trajectory including the last segment
respects eqs. (7)–(8). The plan is built for ``limit_margin``·θ̇_MAX and
``limit_margin``·θ̈_MAX (default 0.99: headroom for rounding).

Sampling (``static.sampling``):

- ``"uniform"``: the seed's plain algorithm, every sample uniform in the box
  (with the reachability test, which the success definition needs);
- ``"guided"`` (default): the seed's "optimal-guided" exploration made
  explicit:

  * half the configuration samples are Gaussian around the weighted
    damped-least-squares step that reduces the pose error at t_k (joint
    motion weighted ``1/(1 − ρ²)`` toward a limit, ``ik.limit_weights``),
    and half the velocity samples around the velocity that tracks the grasp
    frame;
  * the pose cost aims at a pre-grasp point ``standoff·(1 − k/N_int)``
    metres out along the grasp frame's approach axis, the grasp frame being
    the one at t_k once at most ``LEAD_ANGLE`` of tumble is left before t_f,
    and the one at that instant before (``aim_row``);
  * configurations are kept ``θ̇_MAX·Δt_int/4`` inside the joint limits;
  * the clearance is scored at the waypoint, at the segment's midpoint and
    where the arm would stop braking at θ̈_MAX from the rate it arrives with
    (the planner is greedy: a waypoint that is clear but heading into the
    body at speed is not safe);
  * a segment that leaves the joint limits (exact extremum of its profile,
    ``profiles.segment_range``) is penalised by ``costs.LIMIT_PENALTY`` per
    rad, and its midpoint clearance is scored.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp

from .. import kinematics, profiles
from .._util import batched_as, cast_floats
from ..potential import safe_norm
from .capture import CaptureState, refine_capture
from .costs import config_cost, velocity_cost
from .horizon import Timeline, base_at, grasp_at
from .ik import dls, limit_weights, pose_error
from .params import PlanParams, PlanStatic, plan_limits, primitive_goal, profile_cap
from .sampling import col, first_argmin, materialise, reduce_rows, stack_cols, step_draws

LEAD_ANGLE = 0.5  # rad of tumble before t_f over which the approach tracks the grasp frame
N_BLOCKS = 4  # NOISBPP steps in this many blocks; the capture state is refined before blocks 2..


class Trace(NamedTuple):
    """The NOISBPP sample clouds of one scenario, steps k = 2 .. N_int."""

    t: jax.Array  # (N_int-1,) s
    ee_samples: jax.Array  # (N_int-1, N_S, 3) end-effector position of each configuration sample, LVLH
    config_cost: jax.Array  # (N_int-1, N_S) its cost (the arg-min is the waypoint)
    aim: jax.Array  # (N_int-1, 3) the point the pose cost aims at (pre-grasp in guided mode)


def aim_pose(p: PlanParams, static: PlanStatic, gr, k):
    """The pose the approach aims at, at waypoint k: the grasp frame, moved
    ``standoff·(1 − k/N_int)`` out along its approach axis (guided mode)."""
    if static.sampling != "guided":
        return gr.T
    off = p.standoff * (1.0 - k / static.n_int)
    return gr.T.at[:3, 3].add(-off * gr.T[:3, 2])


def aim_row(p: PlanParams, static: PlanStatic, tl: Timeline, cap, i_k):
    """Guidance row of the grasp frame the approach aims at from t_k: t_k
    itself once the target has at most ``LEAD_ANGLE`` of tumble left before
    t_f (|ω|·(t_f − t_k)), and before that the instant LEAD_ANGLE before
    t_f, which the arm waits at (zero twist). Tracking a fast-tumbling
    fixture over the whole approach drags the arm round the far side of
    the body."""
    if static.sampling != "guided":
        return i_k
    w = safe_norm(tl.tw[jnp.clip(i_k, 0, tl.tw.shape[0] - 1)])
    n_lead = LEAD_ANGLE / (jnp.maximum(w, 1e-9) * p.guidance.dt)
    n_lead = jnp.minimum(n_lead, 1e6).astype(jnp.int32)
    return jnp.maximum(i_k, cap.i_f - n_lead)


class StepAim(NamedTuple):
    """What step k aims at: the base at t_k and the grasp frame's target."""

    Tb: jax.Array  # (4, 4) base pose at t_k, LVLH
    xb: jax.Array  # (6,) base twist [ṙ; ω], LVLH
    T_aim: jax.Array  # (4, 4) the pose the configuration cost aims at
    twist_gr: jax.Array  # (6,) the twist the velocity cost aims at (0 while the arm waits)
    wgrow: jax.Array  # () growth of the pose and twist weights, (k/N_int)^growth


class Box(NamedTuple):
    """Step k's sampling box and the reference state (row 0 of the clouds)."""

    ri: tuple  # ``profiles.rate_interval_fn`` of the capture state, per joint, (N, 1) each
    q_ref: jax.Array  # (N,) the straight-to-capture profile's state at t_k
    qd_ref: jax.Array  # (N,)
    q_lo: jax.Array  # (N,) the configuration box
    q_hi: jax.Array  # (N,)


def step_aim(p: PlanParams, static: PlanStatic, tl: Timeline, cap: CaptureState, k, i_k) -> StepAim:
    """The base pose at t_k and what the costs aim at: the grasp frame at
    t_k, but never more than LEAD_ANGLE of tumble before t_f (``aim_row``);
    guided, a pre-grasp standing off along the approach axis (out of the
    target), shrinking to 0 at t_f, so the hand comes in from outside."""
    Tb, xb = base_at(tl, i_k)
    i_aim = aim_row(p, static, tl, cap, i_k)
    gr = grasp_at(p, tl, i_aim)
    twist_gr = jnp.where(i_aim == i_k, 1.0, 0.0) * jnp.concatenate([gr.v, gr.omega])
    T_aim = aim_pose(p, static, gr, k)
    return StepAim(Tb, xb, T_aim, twist_gr, (k / static.n_int) ** p.weights.growth)


def config_box(p: PlanParams, n_guided: int, cap: CaptureState, q, qd, T, R) -> Box:
    """Reachability of the capture state (closed form, per joint): the rate
    interval of any waypoint position, the reference state, and the box.

    The box is the seed's eq. (8) box around q + q̇T, within the joint
    limits (eq. 6; guided: with a margin for the overshoot between
    waypoints), narrowed to the positions from which t_f is reachable."""
    arm = p.arm
    v_cap, a_cap = plan_limits(p)
    ri = profiles.rate_interval_fn(col(q), col(qd), T, col(cap.q), col(cap.qd), R, col(v_cap), col(a_cap))
    seg_ref = profiles.segment(q, qd, cap.q, cap.qd, T + R, profile_cap(p))
    q_ref, qd_ref, _ = profiles.evaluate(seg_ref, q, qd, cap.q, cap.qd, T + R, T)
    x_lo, x_hi = profiles.position_interval(q, qd, T, cap.q, cap.qd, R, v_cap, a_cap)
    half_range = 0.5 * (arm.q_max - arm.q_min)
    reach = 0.25 * a_cap * T * T
    if n_guided:
        margin = jnp.minimum(0.25 * arm.qd_max * T, 0.25 * half_range)
        b_lo, b_hi = arm.q_min + margin, arm.q_max - margin
    else:
        b_lo, b_hi = arm.q_min, arm.q_max
    # 1e-9 rad inside the reachable positions: samples clipped onto the
    # boundary would be judged reachable or not by rounding alone.
    r_lo, r_hi = jnp.maximum(x_lo + 1e-9, b_lo), jnp.minimum(x_hi - 1e-9, b_hi)
    q_lo = jnp.maximum(q + qd * T - reach, r_lo)
    q_hi = jnp.minimum(q + qd * T + reach, r_hi)
    # Where the seed's box misses the reachable set, sample the reachable set.
    miss = q_lo > q_hi
    q_lo, q_hi = jnp.where(miss, r_lo, q_lo), jnp.where(miss, r_hi, q_hi)
    q_lo, q_hi = jnp.minimum(q_lo, q_hi), jnp.maximum(q_lo, q_hi)
    q_lo, q_hi, q_ref, qd_ref = materialise(q_lo, q_hi, q_ref, qd_ref)
    return Box(ri, q_ref, qd_ref, q_lo, q_hi)


def choose_configuration(
    p: PlanParams, n_guided: int, q, qd, T, aim: StepAim, box: Box, u, f32: bool = False
):
    """Algorithm 1, steps 2-3: N_S configurations (uniform in the box, and
    guided: around the weighted DLS step toward the aim), scored; returns
    the best ``q_k``, the cloud (N_S, N) and its costs (N_S,).

    ``f32`` (static, ``planner.cloud_precision: float32``): the costs are
    computed in float32 (the FK, manipulability and clearances of the
    cloud, and the contact test that makes a sample's cost infinite), then
    taken back to float64 for the reachability mask and the arg-min. The
    draws, the reachability tests and the chosen waypoint stay float64, and
    every check of the plan is float64, so rounding can change which sample
    is chosen, never what is checked. The velocity cloud stays float64: in
    float32 it gained nothing measurable and changed 7 of 2,000 paired
    classifications (docs/scaling.md)."""
    arm, n_s = p.arm, u.shape[2]
    q_lo, q_hi, q_ref = box.q_lo, box.q_hi, box.q_ref
    uq = u[0]  # (N, N_S): the cloud is built, stored and scored joint-major (``stack_cols``)
    qs = col(q_lo) + col(q_hi - q_lo) * uq[:, n_guided:]
    if n_guided:
        q_pred = q + qd * T
        T_ee = kinematics.forward(arm, aim.Tb, q_pred)
        Jm0 = kinematics.jacobian(arm, aim.Tb, q_pred)[:, 6:]
        w_pred = limit_weights(q_pred, arm.q_min, arm.q_max)
        q_aim = q_pred + dls(Jm0, pose_error(T_ee, aim.T_aim), p.ik_damping, w_pred)
        sig = 0.25 * (q_hi - q_lo) + 1e-9
        q_aim, sig = materialise(q_aim, sig)
        gq = jnp.clip(col(q_aim) + col(sig) * uq[:, :n_guided], col(q_lo), col(q_hi))
        qs = stack_cols(gq, qs)
    qs = stack_cols(col(q_ref), qs[:, 1:])
    lo, hi = profiles.apply_rate_interval(box.ri, qs)
    reachable = reduce_rows(jnp.logical_and, lo <= hi)
    args = (p, T, qs, q, qd, aim.Tb, aim.T_aim, aim.wgrow)
    if f32:
        args = cast_floats(args, jnp.float32)
    cq = config_cost(args[0], args[1], bool(n_guided), *args[2:]).astype(qs.dtype)
    # The reference (row 0) is always a candidate, the last resort. It is
    # the only sample that can lie outside the joint limits (the
    # minimum-acceleration profile to the capture state can overshoot
    # them), and there it is only the last resort: JOINT_LIMIT on 1,000
    # Envisat-class scenarios 6 -> 3, at N_S = 16 21 -> 11 (issue 12).
    ref_inside = jnp.all((q_ref >= arm.q_min) & (q_ref <= arm.q_max))
    reachable = reachable.at[0].set(reachable[0] & ref_inside)
    first = jnp.arange(n_s) == 0
    cq = jnp.where(jnp.isfinite(cq) & reachable, cq, jnp.where(first, 1e300, jnp.inf))
    return qs[:, first_argmin(cq)], qs.T, cq


def choose_velocity(p: PlanParams, n_guided: int, q, qd, q_k, T, aim: StepAim, box: Box, u):
    """Algorithm 1, step 4: N_S velocities at ``q_k``, drawn in the exact
    interval that keeps both the segment and the rest of the way to the
    capture state within the limits (guided: half around the velocity that
    tracks the aim's twist), scored; returns the best ``qd_k``."""
    arm = p.arm
    _, a_cap = plan_limits(p)
    qd_ref = box.qd_ref
    v_lo, v_hi = (x[:, 0] for x in profiles.apply_rate_interval(box.ri, q_k[:, None]))
    empty = v_lo > v_hi  # rounding at a boundary only (q_k passed the test)
    v_mid = jnp.clip(qd_ref, jnp.minimum(v_lo, v_hi), jnp.maximum(v_lo, v_hi))
    v_lo, v_hi = jnp.where(empty, v_mid, v_lo), jnp.where(empty, v_mid, v_hi)
    # A joint must be able to stop before its limit at θ̈_MAX (eq. 6; where
    # that leaves no rate in the interval, the interval is kept).
    v_stop_hi = jnp.sqrt(2.0 * a_cap * jnp.maximum(arm.q_max - q_k, 0.0))
    v_stop_lo = -jnp.sqrt(2.0 * a_cap * jnp.maximum(q_k - arm.q_min, 0.0))
    s_lo, s_hi = jnp.maximum(v_lo, v_stop_lo), jnp.minimum(v_hi, v_stop_hi)
    ok_stop = s_lo <= s_hi
    v_lo, v_hi = jnp.where(ok_stop, s_lo, v_lo), jnp.where(ok_stop, s_hi, v_hi)
    v_lo, v_hi = materialise(v_lo, v_hi)
    Jfull = kinematics.jacobian(arm, aim.Tb, q_k)
    Jb, Jm = Jfull[:, :6], Jfull[:, 6:]
    uv = u[1]  # (N, N_S), joint-major as the configurations
    vs = col(v_lo) + col(v_hi - v_lo) * uv[:, n_guided:]
    if n_guided:
        v_aim = dls(Jm, aim.twist_gr - Jb @ aim.xb, p.ik_damping, limit_weights(q_k, arm.q_min, arm.q_max))
        sv = 0.25 * (v_hi - v_lo) + 1e-12
        v_aim, sv = materialise(v_aim, sv)
        gv = jnp.clip(col(v_aim) + col(sv) * uv[:, :n_guided], col(v_lo), col(v_hi))
        vs = stack_cols(gv, vs)
    vs = stack_cols(col(jnp.clip(qd_ref, v_lo, v_hi)), vs[:, 1:])
    cv = velocity_cost(p, T, bool(n_guided), vs, q, qd, q_k, Jm, Jb, aim.xb, aim.twist_gr, aim.wgrow, aim.Tb)
    cv = jnp.where(jnp.isfinite(cv), cv, jnp.inf)
    return vs[:, first_argmin(cv)]


def noisbpp_step(p: PlanParams, static: PlanStatic, tl: Timeline, cap: CaptureState, carry, xs_k):
    """One step of Algorithm 1: the waypoint (θ_k, θ̇_k) at t_k from the
    previous one ``carry`` (``lax.scan`` body; ``xs_k`` = (k, guidance row
    of t_k, key)). Returns the new carry and what the scan stacks."""
    q, qd = carry
    k, i_k, key_k = xs_k
    n_s = static.n_samples
    n_guided = n_s // 2 if static.sampling == "guided" else 0
    T = tl.dt_int
    # From t_k to t_f; jerk-limited, the primitive's goal and time.
    q_g, R = primitive_goal(p, static, cap.q, cap.qd, (static.n_int - k) * T)
    aim = step_aim(p, static, tl, cap, k, i_k)
    box = config_box(p, n_guided, cap._replace(q=q_g), q, qd, T, R)
    u = step_draws(key_k, n_s, n_guided, q.shape[-1], q.dtype)
    q_k, qs, cq = choose_configuration(p, n_guided, q, qd, T, aim, box, u, static.cloud_f32)
    qd_k = choose_velocity(p, n_guided, q, qd, q_k, T, aim, box, u)
    if static.record:
        ee_s = jax.vmap(lambda qq: kinematics.forward(p.arm, aim.Tb, qq)[:3, 3])(qs)
        return (q_k, qd_k), (q_k, qd_k, ee_s, cq, aim.T_aim[:3, 3])
    return (q_k, qd_k), (q_k, qd_k)


def masked_step(step, static: PlanStatic, c, x):
    """``step(c, x[:3])`` (a ``noisbpp_step``) where ``x[3]``, else the carry
    ``c`` unchanged and zeros: the padding steps of the last block of an
    approach are skipped, not computed and discarded. ``x[3]`` is the same
    for every scenario (not batched), so under the scenario vmap this stays
    a branch: the 24th step of 23 was 4% of the clouds' work, and the step
    compiled as a branch runs faster besides (``jaxplan sweep`` of
    bench.yaml x1.14-1.17, docs/scaling.md)."""

    def skip(c, xk):
        zq = jnp.zeros_like(c[0])
        if static.record:
            n_s, dt = static.n_samples, zq.dtype
            return c, (zq, zq, jnp.zeros((n_s, 3), dt), jnp.zeros(n_s, dt), jnp.zeros(3, dt))
        return c, (zq, zq)

    return jax.lax.cond(x[3], step, skip, c, x[:3])


def approach(p: PlanParams, static: PlanStatic, tl: Timeline, cap: CaptureState, idx, key):
    """The NOISBPP waypoints over k = 2 .. N_int (rows 1 .. N_int-1 of the
    guidance rows ``idx`` of t_1 .. t_{N_int+1}), from the arm at rest at q0.

    In N_BLOCKS blocks of equal length (the last padded with steps that
    are skipped, ``masked_step``): the capture state is refined from the
    waypoint reached at the start of every block but the first
    (``refine_capture``). One scan over blocks compiles the step once.
    Returns ``(cap, hist)``: the final capture state, and the scan's
    stacked outputs, (N_int-1, ...) each."""
    ks = jnp.arange(1, static.n_int, dtype=p.q0.dtype)
    keys = jax.random.split(key, static.n_int - 1)
    qd0 = jnp.zeros_like(p.q0)
    n_steps = static.n_int - 1
    B = max(1, min(N_BLOCKS, n_steps))
    L = -(-n_steps // B)

    def blocks(x):
        x = jnp.concatenate([x, jnp.repeat(x[-1:], B * L - n_steps, axis=0)])
        return x.reshape((B, L) + x.shape[1:])

    valid = (jnp.arange(B * L) < n_steps).reshape(B, L)

    def block(state, xb):
        carry, cap = state
        b, ks_b, idx_b, keys_b, valid_b = xb
        refined = refine_capture(p, static, tl, cap, carry[0], carry[1], ks_b[0] - 1)
        cap = jax.tree_util.tree_map(lambda n, o: jnp.where(b > 0, n, o), refined, cap)

        def inner(c, x):
            return masked_step(lambda c, xk: noisbpp_step(p, static, tl, cap, c, xk), static, c, x)

        carry, h = jax.lax.scan(inner, carry, (ks_b, idx_b, keys_b, valid_b))
        return (carry, cap), h

    xs_b = (jnp.arange(B), blocks(ks), blocks(idx[1:-1]), blocks(keys), valid)
    state0 = batched_as(((p.q0, qd0), cap), cap.q)  # traced once, not once per batching pass
    (_, cap), h = jax.lax.scan(block, state0, xs_b)
    hist = jax.tree_util.tree_map(lambda x: x.reshape((B * L,) + x.shape[2:])[:n_steps], h)
    return cap, hist
