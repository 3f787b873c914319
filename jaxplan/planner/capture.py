"""Phase 2, the capture state: t_f, θ_f and θ̇_f, decided *first* so that the
approach can be built to reach them within the limits (SPEC §2.4: the
capture instant inside the window, IK to the grasp frame with the base pose
at t_f, ``θ̇ = J_m⁺(Ẋ_gr − J_Cb Ẋ_Cb)``).

Candidates are the instant of least grasp-to-shoulder distance in each of
``N_TF`` parts of the window, each with the IK started from q0 (re-solved
later from the approach by ``refine_capture``), solved in parallel
(``vmap``). The joint rates at t_f are ``θ̇ = J_m⁺(Ẋ_gr − J_Cb Ẋ_Cb)`` plus
the null-space motion that minimises the largest |θ̇_i|/θ̇_MAX,i
(``capture_rates``: exact, over the breakpoints of that piecewise linear
function); near a singularity J_m⁺ gives large rates and the candidate
loses. A candidate is feasible when its IK converged, its rates are within
the limits, it is reachable from the arm at rest at t_start and its links
clear the target and the base; among feasible ones the least
``max |θ̇_i|/θ̇_MAX,i + w_min / w(θ_f)`` wins (rate headroom, then
manipulability).
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp

from .. import dynamics, kinematics, profiles
from ..potential import safe_norm
from .clearance import clearance_of_q_soa
from .floating import kept_momentum
from .horizon import Timeline, base_at, grasp_at, window_start
from .ik import ik_dls
from .params import PlanParams, PlanStatic, plan_limits, primitive_goal
from .sampling import solid

N_TF = 8  # capture-instant candidates: the best instant of each eighth of the window
RHO_COMMIT = 0.5  # in time order: commit to the first candidate with capture rates <= this share of limits


class CaptureState(NamedTuple):
    """Phase 2: the state the arm must be in at t_f."""

    i_f: jax.Array  # () int, guidance row of t_f
    q: jax.Array  # (N,) joint angles at t_f (IK), rad
    qd: jax.Array  # (N,) joint rates at t_f, rad/s
    ik_ok: jax.Array  # () bool, IK converged
    ik_iters: jax.Array  # () int
    ik_residual: jax.Array  # () m + rad
    feasible: jax.Array  # () bool: rates within the limits, reachable from rest, links clear


def capture_rates(Jm, twist, v_cap):
    """Joint rates with ``J_m θ̇ = twist`` that minimise max_i |θ̇_i| / v_cap_i.

    The minimum-norm solution by SVD, plus the multiple λ of the first
    null-space direction (N > 6) at which the largest scaled rate is least:
    that function of λ is convex and piecewise linear, so its minimum lies
    where two scaled rates meet with opposite slopes, and every such
    breakpoint is tried. Singular values are floored at 1e-9, so a
    singular J_m gives large, finite rates."""
    N = Jm.shape[1]
    U, S, Vt = jnp.linalg.svd(Jm, full_matrices=True)
    r = min(6, N)
    v = Vt[:r].T @ ((U.T @ twist)[:r] / jnp.maximum(S[:r], 1e-9))
    if N <= 6:
        return v
    a, b = v / v_cap, Vt[6] / v_cap
    ai, aj, bi, bj = a[:, None], a[None, :], b[:, None], b[None, :]

    def cross(num, den):
        ok = jnp.abs(den) > 1e-12
        return jnp.where(ok, num / jnp.where(ok, den, 1.0), 0.0).reshape(-1)

    lam = jnp.concatenate([jnp.zeros(1, v.dtype), cross(aj - ai, bi - bj), cross(-aj - ai, bi + bj)])
    f = jnp.max(jnp.abs(a[None, :] + lam[:, None] * b[None, :]), axis=1)
    # Where the minimum is flat (the largest rate has no null-space
    # component), the least |λ| among the minimisers: a tie broken by
    # rounding would make a batched and a single plan differ.
    flat = f <= jnp.min(f) * (1.0 + 1e-9) + 1e-15
    return v + lam[jnp.argmin(jnp.where(flat, jnp.abs(lam), jnp.inf))] * Vt[6]


def capture_arm(p: PlanParams):
    """The arm with its limits narrowed, for the capture configuration's IK,
    by the braking distance θ̇_MAX² / (2 θ̈_MAX) (at most a quarter of the
    range): a capture configuration on a limit, with the joint moving away
    from it at t_f, could only be arrived at from beyond it (JOINT_LIMIT on
    10 of 1,000 Envisat-class scenarios, the wrist on its limit, issue 12)."""
    a = p.arm
    v_cap, a_cap = plan_limits(p)
    d = jnp.minimum(v_cap * v_cap / (2.0 * a_cap), 0.25 * (a.q_max - a.q_min))
    return a._replace(q_min=a.q_min + d, q_max=a.q_max - d)


def capture_state(
    p: PlanParams, static: PlanStatic, tl: Timeline, first_feasible: bool = False
) -> CaptureState:
    """t_f, θ_f and θ̇_f: the best of the window-instant × IK-start candidates
    (see the module docstring); with ``first_feasible`` (static), the
    earliest feasible one instead, a decision made in time order
    (``knowledge.commit_window``)."""
    arm, dt = p.arm, p.guidance.dt
    v_cap, a_cap = plan_limits(p)
    i_lo = window_start(p, static, tl.i_arrival, tl.m)
    n_win = jnp.clip(jnp.round((p.window[1] - p.window[0]) / dt).astype(jnp.int32) + 1, 1, static.n_window)
    cand = i_lo + jnp.arange(static.n_window, dtype=jnp.int32)

    def shoulder_dist(i):
        Tb, _ = base_at(tl, i)
        T0 = Tb @ arm.T_mount
        sh = T0[:3, 3] + arm.d[0] * T0[:3, 2]  # joint-2 centre on the joint-1 axis
        return safe_norm(grasp_at(p, tl, i).T[:3, 3] - sh)

    dist = jax.vmap(shoulder_dist)(cand)
    dist = jnp.where(jnp.arange(static.n_window) < n_win, dist, jnp.inf)
    # The best instant of each part of the window (a part past n_win falls
    # back on the best instant overall).
    K = min(N_TF, static.n_window)
    L = -(-static.n_window // K)
    parts = jnp.pad(dist, (0, K * L - static.n_window), constant_values=jnp.inf).reshape(K, L)
    i_c = i_lo + jnp.arange(K, dtype=jnp.int32) * L + jnp.argmin(parts, axis=1).astype(jnp.int32)
    i_c = jnp.where(jnp.isfinite(jnp.min(parts, axis=1)), i_c, cand[jnp.argmin(dist)])
    i_c = jnp.where(p.fixed_tf, i_lo, i_c)
    # Every candidate's IK starts from the arm's initial configuration: IK
    # starts moved along the self-motion led to capture states that the
    # approach does not arrive in; ``refine_capture`` re-solves from it.
    i_all = i_c
    q_init = jnp.broadcast_to(p.q0, (K,) + p.q0.shape)
    T_total = static.n_int * tl.dt_int

    def candidate(i, q_init):
        Tb, xb = base_at(tl, i)
        gr = grasp_at(p, tl, i)
        # A first capture configuration, from the arm's start; it is
        # re-solved from where the approach arrives (``refine_capture``).
        tol = (0.1 * p.tol_position, 0.1 * p.tol_attitude)
        q_f, ok, it, res = ik_dls(arm_ik, Tb, gr.T, q_init, p.ik_damping, static.ik_iters, *tol)
        J = kinematics.jacobian(arm, Tb, q_f)
        qd_f = capture_rates(J[:, 6:], jnp.concatenate([gr.v, gr.omega]) - J[:, :6] @ xb, v_cap)
        rho = jnp.max(jnp.abs(qd_f) / v_cap)
        q_g, T_g = primitive_goal(p, static, q_f, qd_f, T_total)
        reach = jnp.all(profiles.reachable(q_g - p.q0, jnp.zeros_like(q_f), qd_f, T_g, v_cap, a_cap))
        clear = clearance_of_q_soa(p, Tb, q_f[:, None])[0]
        w = kinematics.manipulability(arm, q_f)
        feasible = ok & (rho <= 1.0) & reach & (clear > 0)
        bad = rho + p.w_min / jnp.maximum(w, 1e-12)
        # Any feasible candidate beats every infeasible one; among those, a
        # converged IK first, then reachability.
        bad = bad + jnp.where(feasible, 0.0, 1e3) + jnp.where(ok, 0.0, 1e4) + jnp.where(reach, 0.0, 1e2)
        cs = CaptureState(i, q_f, qd_f, ok, it, res, feasible)
        return cs, jnp.where(jnp.isfinite(bad), bad, jnp.inf)

    arm_ik = capture_arm(p)
    # jit under the vmaps: traced once without batch dimensions, then
    # batched as a jaxpr, 2-3x less tracing than jnp's operators on nested
    # batch tracers (issue 24; the same program, bit for bit).
    cands, bad = jax.vmap(jax.jit(candidate))(i_all, q_init)
    best = jnp.argmin(bad)
    if first_feasible:  # the candidates are in time order, one per part of the window
        rho = jnp.max(jnp.abs(cands.qd) / v_cap[None], axis=1)
        easy = cands.feasible & (rho <= RHO_COMMIT)
        first = jnp.where(jnp.any(easy), jnp.argmax(easy), jnp.argmax(cands.feasible))
        best = jnp.where(jnp.any(cands.feasible), first, best)
    return jax.tree_util.tree_map(lambda x: x[best], cands)


def floating_capture_system(p: PlanParams, J, Tb, h, q_f, twist):
    """(J*, rhs): the capture rates' equation ``J* θ̇ = rhs`` on a
    free-floating base, whose twist at t_f is not fixed but follows θ̇ by
    the conservation of momentum (the generalised Jacobian of Umetani &
    Yoshida): with the system's momentum ``h`` (LVLH, ``floating.kept_momentum``)
    in the axes of the base's attitude ``Tb`` at t_f, h_b, the base twist at
    (q_f, θ̇) is ξ = R (H_b⁻¹ h_b − H_b⁻¹ H_bm θ̇), so J_m θ̇ + J_b ξ = Ẋ_gr
    reads (J_m − J_b R H_b⁻¹ H_bm) θ̇ = Ẋ_gr − J_b R H_b⁻¹ h_b. The momentum
    is exact (the floating base keeps t_start's); the attitude at t_f is
    the one ``tl``'s base floated to: the plan's own in the closing
    (``planner.closed``), the previous plan's in a re-planning pass, an
    estimate the next closing corrects."""
    R = Tb[:3, :3]
    Rb = jnp.zeros((6, 6), R.dtype).at[:3, :3].set(R).at[3:, 3:].set(R)
    Hb, Hbm = dynamics.momentum_matrices(p.arm, p.base_mass, p.base_inertia, q_f)
    sol = jnp.linalg.solve(Hb, jnp.concatenate([Hbm, (Rb.T @ h)[:, None]], axis=1))
    Jb = J[:, :6] @ Rb
    return J[:, 6:] - Jb @ sol[:, :-1], twist - Jb @ sol[:, -1]


def resolve_capture(
    p: PlanParams, static: PlanStatic, tl: Timeline, cap: CaptureState, q, qd, k, q_start=None
) -> tuple[CaptureState, jax.Array]:
    """The capture state at t_f re-solved for the grasp frame of ``tl``, the
    IK started from ``q_start`` (default the waypoint q), and whether it is
    good: converged, its rates within the limits, its links clear, and
    reachable from the waypoint (q, q̇) at t_k in t_f − t_k (``solid``: read
    by every leaf of the callers' selects)."""
    arm = p.arm
    v_cap, a_cap = plan_limits(p)
    Tb, xb = base_at(tl, cap.i_f)
    gr = grasp_at(p, tl, cap.i_f)
    tol = (0.1 * p.tol_position, 0.1 * p.tol_attitude)
    q_ik = q if q_start is None else q_start
    q_f, ok, it, res = ik_dls(capture_arm(p), Tb, gr.T, q_ik, p.ik_damping, static.ik_iters, *tol)
    J = kinematics.jacobian(arm, Tb, q_f)
    twist = jnp.concatenate([gr.v, gr.omega])
    if static.free_floating and tl.ff_T is not None:  # the base floats: it recoils from θ̇_f
        h = kept_momentum(p, tl)
        qd_f = capture_rates(*floating_capture_system(p, J, Tb, h, q_f, twist), v_cap)
    else:
        qd_f = capture_rates(J[:, 6:], twist - J[:, :6] @ xb, v_cap)
    q_g, R = primitive_goal(p, static, q_f, qd_f, (static.n_int - k) * tl.dt_int)
    reach = jnp.all(profiles.reachable(q_g - q, qd, qd_f, R, v_cap, a_cap))
    clear = clearance_of_q_soa(p, Tb, q_f[:, None])[0]
    good = solid(ok & reach & (jnp.max(jnp.abs(qd_f) / v_cap) <= 1.0) & (clear > 0))
    return CaptureState(cap.i_f, q_f, qd_f, ok, it, res, cap.feasible | good), good


def refine_capture(
    p: PlanParams, static: PlanStatic, tl: Timeline, cap: CaptureState, q, qd, k
) -> CaptureState:
    """The capture state re-solved from the waypoint (q, q̇) at t_k: IK to
    the same grasp frame at t_f started from q, and its rates
    (``resolve_capture``). It replaces ``cap`` only if it is feasible *and*
    reachable from (q, q̇) in t_f − t_k, so the guarantee of the module
    docstring is kept; being solved from where the approach has arrived, it
    is the configuration the approach leads to, where the first one (solved
    before any of it) may lie on another branch of the IK that the last
    segments would have to swing over to."""
    new, good = resolve_capture(p, static, tl, cap, q, qd, k)
    return jax.tree_util.tree_map(lambda n, o: jnp.where(good, n, o), new, cap)  # good: solid
