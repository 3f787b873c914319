"""Inverse kinematics of the arm on its base (seed §3.2, the last segment):
damped least squares with a fixed iteration count and a convergence flag
(``ik_dls``), the pose error it drives to zero, and the weighted
damped-least-squares step (``dls``, ``limit_weights``) that the guided
NOISBPP samples reuse.

The IK weights each joint's motion ``1/(1 − ρ²)`` toward its limits, freezes
a joint that sits at a limit and is pushed outward (joint clamping), and
pulls the self-motion back toward its start so that a redundant arm lands
on the solution nearest to it.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from .. import kinematics
from .._util import batched_as
from ..potential import safe_norm

IK_NULL_GAIN = 0.1  # IK: fraction of the way back to q_init per iteration, in the null space


def orientation_error(Ra, Rb):
    """Angle between two rotation matrices, rad; stable near 0 (chordal form)."""
    c = safe_norm((Ra - Rb).reshape(-1)) / (2.0 * jnp.sqrt(2.0))
    return 2.0 * jnp.arcsin(jnp.clip(c, 0.0, 1.0))


def pose_error(T_ee, T_d):
    """6-vector error [r_d − r_ee; ½ vee(R_d R_eeᵀ − R_ee R_dᵀ)] (LVLH)."""
    W = kinematics.matmul_soa(T_d[:3, :3], T_ee[:3, :3].T)
    e_o = 0.5 * jnp.array([W[2, 1] - W[1, 2], W[0, 2] - W[2, 0], W[1, 0] - W[0, 1]])
    return jnp.concatenate([T_d[:3, 3] - T_ee[:3, 3], e_o])


def dls(J, e, lam, w=None):
    """Damped least squares ``W⁻¹Jᵀ (J W⁻¹Jᵀ + λ² I)⁻¹ e``.

    ``w`` (per joint, ≥ 1) weights the joint motion (weighted least norm):
    a large weight makes a joint move less. ``None``: W = I.
    """
    Jw = J if w is None else J / w[None, :]
    JJt = kinematics.matmul_soa(Jw, J.T) + lam**2 * jnp.eye(J.shape[0], dtype=J.dtype)
    return kinematics.matmul_soa(Jw.T, _spd_solve(JJt, e)[:, None])[:, 0]


@jax.jit  # traced once under the scenario vmap (see kinematics.py, issue 24)
def _spd_solve(M, b):
    """``M⁻¹ b`` for a small symmetric positive-definite M (n, n), by an
    unrolled LDLᵀ factorisation.

    Elementwise code that XLA fuses into a few loops over the batch,
    where ``jnp.linalg.solve`` costs an LU and two triangular solves as
    separate LAPACK calls per matrix: the IK's iterations, three solves
    each, were 70% LAPACK calls (issue 12). M here is J W⁻¹Jᵀ + λ²I with
    λ > 0, so its pivots are ≥ λ²."""
    n = M.shape[0]
    zero = jnp.zeros((), M.dtype)
    L = [[None] * n for _ in range(n)]
    d = [None] * n
    for k in range(n):
        d[k] = M[k, k] - sum((L[k][j] * L[k][j] * d[j] for j in range(k)), zero)
        for i in range(k + 1, n):
            L[i][k] = (M[i, k] - sum((L[i][j] * L[k][j] * d[j] for j in range(k)), zero)) / d[k]
    y = [None] * n
    for i in range(n):
        y[i] = b[i] - sum((L[i][j] * y[j] for j in range(i)), zero)
    x = [None] * n
    for i in reversed(range(n)):
        x[i] = y[i] / d[i] - sum((L[j][i] * x[j] for j in range(i + 1, n)), zero)
    return jnp.stack(x)


def limit_weights(q, q_min, q_max):
    """Joint weights ``1 / (1 − ρ²)``, ρ = (q − mid)/half-range, for ``dls``:
    1 at mid-range, growing without bound toward a limit, so that the
    redundant joints take the motion away from a joint near its limit
    (weighted-least-norm joint-limit avoidance, after Chan & Dubey 1995)."""
    rho = (q - 0.5 * (q_max + q_min)) / (0.5 * (q_max - q_min))
    return 1.0 / jnp.maximum(1.0 - rho * rho, 1e-3)


def ik_dls(arm, T_base, T_d, q_init, lam, iters: int, tol_pos, tol_att):
    """Damped-least-squares IK to the frame T_d with the base at T_base.

    Fixed iteration count (static); each step is limited to 0.2 rad and kept
    inside the joint limits. Returns ``(q, converged, iters_used, residual)``,
    with the residual ``‖e_pos‖ + ‖e_att‖`` (m + rad) and ``iters_used`` the
    first iteration at which the tolerances (tol_pos m, tol_att rad) held.
    """

    def err(q):
        T = kinematics.forward(arm, T_base, q)
        return pose_error(T, T_d), T

    def body(i, carry):
        q, first = carry
        T, Jm = kinematics.pose_and_arm_jacobian(arm, T_base, q)  # one FK for both
        e = pose_error(T, T_d)
        ok = (safe_norm(e[:3]) < tol_pos) & (orientation_error(T[:3, :3], T_d[:3, :3]) < tol_att)
        first = jnp.where(ok & (first < 0), i, first)
        w = limit_weights(q, arm.q_min, arm.q_max)
        dq = dls(Jm, e, lam, w)
        # Joint clamping: a joint at a limit that the step pushes outward is
        # frozen (its column removed) and the step recomputed, so that the
        # redundant joints take over instead of the solver stalling there.
        blocked = ((q >= arm.q_max - 1e-9) & (dq > 0)) | ((q <= arm.q_min + 1e-9) & (dq < 0))
        Jc = jnp.where(blocked[None], 0.0, Jm)
        dq = jnp.where(blocked, 0.0, dls(Jc, e, lam, w))
        # Secondary task: the self-motion toward the start, so that the
        # solution is the one nearest q_init rather than wherever the
        # null space drifts (a redundant arm has a continuum of solutions).
        # Faded out as the pose error vanishes: the damped projection is not
        # exactly in the null space, and would hold the solution off it.
        fade = jnp.minimum(1.0, safe_norm(e) / 0.1)
        d0 = jnp.where(blocked, 0.0, IK_NULL_GAIN * fade * (q_init - q))
        dq = dq + d0 - dls(Jc, kinematics.matmul_soa(Jc, d0[:, None])[:, 0], lam)
        dq = dq * jnp.minimum(1.0, 0.2 / jnp.maximum(jnp.max(jnp.abs(dq)), 1e-300))
        q = jnp.clip(q + dq, arm.q_min, arm.q_max)
        return q, first

    carry0 = batched_as((q_init, jnp.asarray(-1, jnp.int32)), T_d)  # traced once under vmap
    q, first = jax.lax.fori_loop(0, iters, body, carry0)
    e, T = err(q)
    att = orientation_error(T[:3, :3], T_d[:3, :3])
    pos = safe_norm(e[:3])
    converged = (pos < tol_pos) & (att < tol_att)
    first = jnp.where(converged & (first < 0), iters, first)
    return q, converged, jnp.where(converged, first, iters), pos + att
