"""The multi-objective costs of NOISBPP (seed §3.2, Algorithm 1, steps 3
and 4): ``config_cost`` scores the configuration samples (pose error to the
aim, joint-limit proximity, manipulability, clearance), ``velocity_cost``
the velocity samples (end-effector twist error, rate-limit proximity, and
the acceleration of the segment that reaches them, eqs. 7–8).

Cost weights grow toward t_f as ``(k/N_int)^growth`` for the pose and
end-effector-velocity terms (the seed's trade-off between exploration early
and convergence late); the caller passes that factor as ``wgrow``.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from .. import kinematics, profiles
from .clearance import clearance_and_w_soa, clearance_of_q_soa, clearances_of_q_soa, clearances_soa, norm_l
from .params import PlanParams, profile_cap
from .sampling import col, reduce_rows, row_buffer

LIMIT_PENALTY = 1e3  # guided mode: cost per rad of a segment beyond a joint limit
SING_GUARD = 6.0  # a configuration sample with w < SING_GUARD·w_min is penalised by SING_PENALTY
SING_PENALTY = 1e3


def _orientation_error_soa(R, R_d):
    """``orientation_error`` of S rotations (3×3 lists of (S,)) to one R_d (3, 3)."""
    c = norm_l([R[i][j] - R_d[i, j] for i in range(3) for j in range(3)]) / (2.0 * jnp.sqrt(2.0))
    return 2.0 * jnp.arcsin(jnp.clip(c, 0.0, 1.0))


# The two NOISBPP cost functions score a whole cloud of S samples at once,
# the samples on the last axis (structure of arrays: every per-sample scalar
# is its own (S,) array, so XLA fuses each stage into one loop over the
# samples; several times faster than vmap of the per-sample form, issue 6).
# ``guided`` (static) adds the terms of the guided mode. Module-level and pure, so that
# benchmarks/bench.py can time them as loop-free kernels.


def config_cost(p: PlanParams, dt_int, guided: bool, q, q_prev, qd_prev, Tb, T_aim, wgrow):
    """Cost of S configuration samples ``q`` (N, S) at one step: pose error to
    ``T_aim`` (weighted by ``wgrow``), joint-limit proximity, manipulability,
    clearance (guided: also at the segment's midpoint and braking point)."""
    arm, W = p.arm, p.weights
    half_range = 0.5 * (arm.q_max - arm.q_min)
    mid = 0.5 * (arm.q_max + arm.q_min)
    jl = reduce_rows(jnp.add, ((q - col(mid)) / col(half_range)) ** 8)

    def pose_terms(qq):
        """(min clearance, manipulability, weighted pose error) of a cloud.

        The pose error is returned as the one weighted sum the cost uses:
        each output of a branch is a fusion of its own on XLA's CPU backend
        (no multi-output fusion there), and each evaluates the cloud's
        forward kinematics again (issue 24)."""
        o, z, R_ee, p_ee = kinematics.frames_soa(arm, Tb, qq)  # qq: (N, S)
        e_pos = norm_l([T_aim[i, 3] - p_ee[i] for i in range(3)])
        e_att = _orientation_error_soa(R_ee, T_aim[:3, :3])
        c_t, c_b = clearances_soa(p, Tb, o + [p_ee])
        w = kinematics.manipulability_soa(o, z, p_ee)
        return jnp.minimum(c_t, c_b), w, W.position * e_pos + W.orientation * e_att

    if guided:
        # Also at the middle of the segment, where the links sweep, and
        # where the arm would stop from the rate it arrives with (a
        # constant-acceleration estimate), braking at θ̈_MAX: the planner
        # is greedy, so a waypoint that is clear but heading into the
        # body at speed is not a safe one.
        def stops():
            v_max = col(arm.qd_max)
            v_end = jnp.clip(2.0 * (q - col(q_prev)) / dt_int - col(qd_prev), -v_max, v_max)
            return q + v_end * jnp.abs(v_end) / (2.0 * col(arm.qdd_max))

        # A loop over the three clouds (the waypoints, the segment
        # midpoints, the braking points), not inline calls: each cloud's
        # FK then reads a buffer (the waypoints, and the previous waypoint
        # and rate) in a branch of its own. Inline, XLA's CPU backend fuses
        # the FKs and their inputs into the cost and re-evaluates the
        # inputs at every use: 4x slower, and 100x once ``sincos`` is
        # inlined (issue 6); the waypoints' own terms, inline in one fusion
        # with the cost, took half of a configuration step, 5x a branch's
        # time (issue 24). A ``switch`` on the loop index (not batched, so
        # a real branch under the scenario vmap) computes what each cloud
        # needs: the pose error at the waypoints, the manipulability there
        # and at the midpoint, the clearance at all three. Each branch
        # builds its own cloud from the waypoints (a few operations per
        # joint, fused into its FK): stacked as the loop's input instead,
        # the three clouds were written out and copied back one per
        # iteration, 10% of a configuration step (issue 24).
        zero = jnp.zeros(q.shape[-1], q.dtype)
        branches = [
            lambda: pose_terms(q),
            lambda: (*clearance_and_w_soa(p, Tb, 0.5 * (q + col(q_prev))), zero),
            lambda: (clearance_of_q_soa(p, Tb, stops()), zero, zero),
        ]
        _, (cl, ws, e_pose) = jax.lax.scan(lambda c, i: (c, jax.lax.switch(i, branches)), None, jnp.arange(3))
        e_pose = e_pose[0]
        # The singularity term of the waypoint alone; the penalty below
        # also at the segment's midpoint: the waypoints can lie either side
        # of a singularity (the elbow straight, q crossing it between them).
        sing = p.w_min / jnp.maximum(ws[0], 1e-12)
        wq = jnp.minimum(ws[0], ws[1])
        # A waypoint or segment midpoint in contact is not a candidate.
        hit = jnp.minimum(cl[0], cl[1]) < 0
        clear = jnp.minimum(cl[0], jnp.minimum(cl[1], cl[2]))
    else:
        clear, wq, e_pose = pose_terms(q)
        hit = clear < 0
        sing = p.w_min / jnp.maximum(wq, 1e-12)
    clear = jnp.exp(-clear / 0.1)
    cost = wgrow * e_pose + W.joint_limit * jl + W.manipulability * sing + W.clearance * clear
    # Near a singularity (w < SING_GUARD·w_min) a sample is all but ruled
    # out: the plain w_min/w term is outweighed by the pose error while the
    # grasp is still out of reach, and the arm would stretch through the
    # elbow singularity toward it.
    cost = cost + jnp.where(wq < SING_GUARD * p.w_min, SING_PENALTY, 0.0)
    return jnp.where(hit, jnp.inf, cost)


def velocity_cost(
    p: PlanParams, dt_int, guided: bool, qd, q_prev, qd_prev, q_k, Jm, Jb, xb, twist_gr, wgrow, Tb
):
    """Cost of S velocity samples ``qd`` (N, S) at the waypoint ``q_k``:
    end-effector twist error, joint-rate proximity, the acceleration of the
    segment's minimum-acceleration profile (``profiles.segment``) against
    θ̈_MAX (guided: its excursion past the joint limits and the clearance at
    its midpoint)."""
    arm, W = p.arm, p.weights
    lo_lim, hi_lim = arm.q_min, arm.q_max
    N = qd.shape[0]
    # qd: (N, S). J_m q̇ as N broadcast multiply-adds per row.
    base_tw = Jb @ xb - twist_gr
    e_v = norm_l([base_tw[r] + sum(Jm[r, k] * qd[k] for k in range(N)) for r in range(6)])
    vl = reduce_rows(jnp.add, (qd / col(arm.qd_max)) ** 8)
    q0, v0, q1 = col(q_prev), col(qd_prev), col(q_k)
    seg = profiles.segment(q0, v0, q1, qd, dt_int, col(profile_cap(p)))
    acc = reduce_rows(jnp.maximum, seg.a / col(arm.qdd_max))
    cost = wgrow * W.velocity * e_v + W.velocity_limit * vl + W.acceleration * acc**2
    if guided:
        # The segment itself must stay inside the joint limits (the profile
        # can overshoot the waypoints): a steep penalty on the excess.
        s_lo, s_hi = profiles.segment_range(seg, q0, v0, q1, qd, dt_int)
        excess = jnp.maximum(col(lo_lim) - s_lo, 0.0) + jnp.maximum(s_hi - col(hi_lim), 0.0)
        cost = cost + LIMIT_PENALTY * reduce_rows(jnp.add, excess)
        # Clearance at the segment's true midpoint, which v1 shapes.
        q_mid = profiles.evaluate(seg, q0, v0, q1, qd, dt_int, 0.5 * dt_int)[0]
        # Into a buffer before its FK and clearances read it: fused into
        # them instead, the profile evaluation is re-evaluated at every use
        # (issue 24).
        q_mid = row_buffer([q_mid[k] for k in range(N)])
        c_t, c_b = clearances_of_q_soa(p, Tb, q_mid)
        cost = cost + W.clearance * jnp.exp(-jnp.minimum(c_t, c_b) / 0.1)
    return cost
