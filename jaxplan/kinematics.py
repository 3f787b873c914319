"""Free-flying manipulator kinematics: standard DH forward kinematics,
the system Jacobian on a moving base, and Yoshikawa manipulability.

Conventions (SPEC §2): homogeneous transforms are 4×4;
``T_EE = T_base · T_mount · Π A_i(q_i) · T_tool`` with the standard DH link
transform ``A_i = Rz(θ_i)·Tz(d_i)·Tx(a_i)·Rx(α_i)``, ``θ_i = q_i + θ_offset_i``.
Joint i (revolute) rotates about the z axis of frame i−1. Lengths in m,
angles in rad.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp

from ._util import sincos
from .attitude import skew

# The functions below that the planner calls under its scenario ``vmap`` are
# jitted: each is traced once per input signature without batch dimensions
# and batched as a jaxpr, where jnp's operators on batch tracers cost 2-3x
# more to trace. XLA inlines the calls, so the compiled program computes the
# same bits (issue 24: the smoke program's tracing 6.2 -> 3.6 s).

__all__ = [
    "Arm",
    "dh_transform",
    "link_frames",
    "forward",
    "jacobian",
    "manipulability",
    "matmul_soa",
    "frames_soa",
    "manipulability_soa",
]


class Arm(NamedTuple):
    """Arm geometry and limits (a pytree; N = number of joints, static by shape).

    Fields:
      d: (N,) DH link offsets, m.
      a: (N,) DH link lengths, m.
      alpha: (N,) DH link twists, rad.
      theta_offset: (N,) joint-angle offsets, rad.
      T_mount: (4, 4) chaser base body frame → joint-1 (DH frame 0) frame.
      T_tool: (4, 4) last DH frame → end-effector frame.
      q_min, q_max: (N,) joint limits, rad (eq. 6).
      qd_max: (N,) joint-rate limits, rad/s (eq. 7).
      qdd_max: (N,) joint-acceleration limits, rad/s² (eq. 8).
      link_mass: (N,) link masses, kg (``dynamics``; None: not given).
      link_com: (N, 3) each link's centre of mass in its DH frame i, m.
      link_inertia: (N, 3, 3) each link's inertia about its centre of
        mass, in DH frame i's axes, kg·m².
      tau_max: (N,) joint torque limits, N·m (JOINT_TORQUE).
    """

    d: jax.Array
    a: jax.Array
    alpha: jax.Array
    theta_offset: jax.Array
    T_mount: jax.Array
    T_tool: jax.Array
    q_min: jax.Array
    q_max: jax.Array
    qd_max: jax.Array
    qdd_max: jax.Array
    link_mass: jax.Array | None = None
    link_com: jax.Array | None = None
    link_inertia: jax.Array | None = None
    tau_max: jax.Array | None = None

    @property
    def n_joints(self) -> int:
        return self.d.shape[-1]


def dh_transform(theta, d, a, alpha):
    """Standard DH link transform ``Rz(θ)·Tz(d)·Tx(a)·Rx(α)`` (4×4)."""
    ct, st = jnp.cos(theta), jnp.sin(theta)
    ca, sa = jnp.cos(alpha), jnp.sin(alpha)
    z, o = jnp.zeros_like(ct), jnp.ones_like(ct)
    ca, sa, d, a = (jnp.broadcast_to(x, ct.shape) for x in (ca, sa, d, a))
    return jnp.stack(
        [
            jnp.stack([ct, -st * ca, st * sa, a * ct], -1),
            jnp.stack([st, ct * ca, -ct * sa, a * st], -1),
            jnp.stack([z, sa, ca, d], -1),
            jnp.stack([z, z, z, o], -1),
        ],
        -2,
    )


@jax.jit
def link_frames(arm: Arm, T_base, q):
    """All DH frames in LVLH.

    Returns:
      ``(frames, T_ee)``: frames (N+1, 4, 4) with row i the DH frame i
      (row 0 = frame 0, after the mount; joint i+1 rotates about its z axis),
      and the end-effector transform (4, 4).
    """
    A = dh_transform(q + arm.theta_offset, arm.d, arm.a, arm.alpha)
    T = matmul_soa(T_base, arm.T_mount)
    frames = [T]
    for i in range(A.shape[0]):  # N is static: unrolled
        T = matmul_soa(T, A[i])
        frames.append(T)
    return jnp.stack(frames), matmul_soa(T, arm.T_tool)


def matmul_soa(A, B):
    """Product of two small matrices as broadcast multiply-adds.

    Under ``vmap`` over thousands of samples this is a fused elementwise
    loop that vectorises across the samples (structure of arrays); the same
    product written ``A @ B`` becomes a batched dot of tiny matrices, about
    4× slower on a CPU (benchmarks/bench.py, issue 6)."""
    return jnp.sum(A[..., :, :, None] * B[..., None, :, :], axis=-2)


def forward(arm: Arm, T_base, q):
    """End-effector pose in LVLH, ``T_base·T_mount·Π A_i·T_tool`` (4×4).

    Args:
      arm: the arm.
      T_base: (4, 4) chaser base body → LVLH.
      q: (N,) joint angles, rad.
    """
    return link_frames(arm, T_base, q)[1]


@jax.jit
def pose_and_arm_jacobian(arm: Arm, T_base, q):
    """``(forward(arm, T_base, q), jacobian(arm, T_base, q)[:, 6:])`` from
    one pass of the frames (the IK's iterations need both)."""
    frames, T_ee = link_frames(arm, T_base, q)
    p = T_ee[:3, 3]
    z = frames[:-1, :3, 2]  # (N, 3) joint axes
    o = frames[:-1, :3, 3]  # (N, 3) joint origins
    return T_ee, jnp.concatenate([jnp.cross(z, p[None, :] - o).T, z.T], axis=0)


@jax.jit
def jacobian(arm: Arm, T_base, q):
    """System Jacobian ``J = [J_Cb  J_m]``, shape (6, 6+N).

    Rows ``[ṙ_EE; ω_EE]`` in LVLH; columns ``[ṙ_Cb (3); ω_Cb (3); q̇ (N)]``
    with the base velocities in LVLH. The base block is
    ``[[I, −[(r_EE − r_Cb)×]], [0, I]]``; joint i's column is
    ``[z_{i−1} × (r_EE − o_{i−1}); z_{i−1}]``.
    """
    T_ee, Jm = pose_and_arm_jacobian(arm, T_base, q)
    p = T_ee[:3, 3]
    eye = jnp.eye(3, dtype=p.dtype)
    r = p - T_base[:3, 3]
    Jb = jnp.block([[eye, -skew(r)], [jnp.zeros_like(eye), eye]])
    return jnp.concatenate([Jb, Jm], axis=1)


@jax.jit
def manipulability(arm: Arm, q):
    """Yoshikawa manipulability ``sqrt(det(J_m J_mᵀ))`` of the arm alone.

    Independent of the base pose (a rotation leaves the determinant unchanged).
    Safe at singular configurations: 0 there, with a finite gradient.

    An arm of fewer than 6 joints has ``det(J_m J_mᵀ) = 0`` everywhere (rank
    N < 6); for it the measure is ``sqrt(det(J_mᵀ J_m))``, the product of
    J_m's N singular values as for N ≥ 6, 0 only where J_m loses rank.
    """
    T = jnp.eye(4, dtype=jnp.result_type(q, float))
    Jm = jacobian(arm, T, q)[:, 6:]
    det = _det_spd(matmul_soa(Jm, Jm.T) if Jm.shape[1] >= 6 else matmul_soa(Jm.T, Jm))
    pos = det > 0
    return jnp.where(pos, jnp.sqrt(jnp.where(pos, det, 1.0)), 0.0)


def _det_spd(M):
    """Determinant of a small symmetric positive semi-definite matrix by
    division-free Gaussian elimination without pivoting (stable for SPD),
    unrolled (``_det_spd_lists``).

    A pivot below 1e-12 of the largest diagonal entry counts as zero (the
    matrix is singular to working precision): the determinant is then 0,
    with a finite gradient. Elementwise over a ``vmap`` batch, unlike the
    LAPACK LU behind ``jnp.linalg.det``."""
    n = M.shape[-1]
    return _det_spd_lists([[M[i, j] for j in range(n)] for i in range(n)])


@jax.jit
def frames_soa(arm: Arm, T_base, q):
    """DH frames of S configurations at once, the samples on the last axis.

    The structure-of-arrays form of ``link_frames`` for the NOISBPP sample
    clouds: every entry of every frame is its own (S,) array, held in Python
    lists (never stacked), so XLA sees one elementwise graph over the
    samples and fuses it. ``T·A_i`` is applied as its two rotations
    (``Rz(θ)`` then ``Rx(α)``, two columns each) and one translation instead
    of a 4×4 product: 30 multiply-adds per joint instead of 64 (issue 6).

    Args:
      arm: the arm.
      T_base: (4, 4) chaser base body → LVLH (one for all samples).
      q: (N, S) joint angles, rad.

    Returns:
      ``(o, z, R_ee, p_ee)`` as nested lists of (S,) arrays, in LVLH:
      ``o[k][i]`` the origin of DH frame k (k = 0..N), ``z[k][i]`` the axis
      of joint k+1 (the z axis of frame k, k = 0..N−1), ``R_ee[i][j]`` and
      ``p_ee[i]`` the end-effector pose.
    """
    S = q.shape[-1]
    T0 = matmul_soa(T_base, arm.T_mount)
    R = [[jnp.broadcast_to(T0[i, j], (S,)) for j in range(3)] for i in range(3)]
    t = [jnp.broadcast_to(T0[i, 3], (S,)) for i in range(3)]
    ca, sa = jnp.cos(arm.alpha), jnp.sin(arm.alpha)
    o, z = [t], []
    for k in range(q.shape[0]):  # N is static: unrolled
        zc = [R[i][2] for i in range(3)]
        z.append(zc)
        sk, ck = sincos(q[k] + arm.theta_offset[k])  # vectorised with the products (issue 6)
        x = [R[i][0] * ck + R[i][1] * sk for i in range(3)]  # R·Rz(θ)
        y = [R[i][1] * ck - R[i][0] * sk for i in range(3)]
        t = [t[i] + arm.d[k] * zc[i] + arm.a[k] * x[i] for i in range(3)]  # ·Tz(d)·Tx(a)
        R = [[x[i], y[i] * ca[k] + zc[i] * sa[k], zc[i] * ca[k] - y[i] * sa[k]] for i in range(3)]  # ·Rx(α)
        o.append(t)
    Tt = arm.T_tool
    p_ee = [t[i] + sum(R[i][j] * Tt[j, 3] for j in range(3)) for i in range(3)]
    R_ee = [[sum(R[i][j] * Tt[j, m] for j in range(3)) for m in range(3)] for i in range(3)]
    return o, z, R_ee, p_ee


@jax.jit
def manipulability_soa(o, z, p_ee):
    """``manipulability`` of S configurations from their ``frames_soa``.

    Uses the frames in LVLH: J_m there is the base-frame one rotated
    blockwise, which leaves det(J_m J_mᵀ) unchanged. Returns (S,).
    """
    cols = []
    for zk, ok in zip(z, o[:-1], strict=False):
        r = [p_ee[i] - ok[i] for i in range(3)]
        lin = [zk[1] * r[2] - zk[2] * r[1], zk[2] * r[0] - zk[0] * r[2], zk[0] * r[1] - zk[1] * r[0]]
        cols.append(lin + zk)
    if len(cols) < 6:  # fewer than 6 joints: det(J_mᵀ J_m) (see ``manipulability``)
        n = len(cols)
        M = [[None] * n for _ in range(n)]
        for a in range(n):
            for b in range(a, n):
                M[a][b] = M[b][a] = sum(x * y for x, y in zip(cols[a], cols[b], strict=True))
        det = _det_spd_lists(M)
        pos = det > 0
        return jnp.where(pos, jnp.sqrt(jnp.where(pos, det, 1.0)), 0.0)
    M = [[None] * 6 for _ in range(6)]
    for a in range(6):
        for b in range(a, 6):
            M[a][b] = M[b][a] = sum(col[a] * col[b] for col in cols)
    det = _det_spd_lists(M)
    pos = det > 0
    return jnp.where(pos, jnp.sqrt(jnp.where(pos, det, 1.0)), 0.0)


def _det_spd_lists(M):
    """``_det_spd`` of a matrix held as an n×n list of entries (scalars, or
    (S,) arrays for S matrices at once): the one implementation of both.

    Division-free elimination: step k replaces each later row by p_k·row_i
    − M_ik·row_k, so the submatrix left after step k is c_{k+1} times the
    Schur complement of plain elimination, with c_0 = 1 and c_{k+1} =
    c_k·p_k (p_k the scaled pivot). The determinant is then
    Π_k p_k^(k+2−n), one division at the end. With a division per pivot,
    XLA's CPU backend made each reciprocal a fusion of its own (a divide
    is "expensive", so it is not duplicated into its users) and
    re-evaluated everything upstream of it, the sample cloud's forward
    kinematics included, in each: 8 fusions and six copies of the FK for a
    cloud's clearance and manipulability, 3 fusions without (issue 24).
    The scaled pivots are products of the plain ones, p_5 carrying p_0 to
    the power 16 (for the 6×6 Gram matrix, n ≤ 6 here), so plain pivots
    within 1e±9 (m² and m) keep every product inside float64's range
    (tested from 1e-8 to 1e8 against NumPy).

    A pivot with p_k ≤ 1e-12·c_k·(the largest diagonal entry), i.e. a plain
    pivot below 1e-12 of it, counts as zero (the matrix is singular to
    working precision): the determinant is then 0, with a finite
    gradient."""
    n = len(M)
    M = [list(row) for row in M]
    big = jnp.abs(M[0][0])
    for k in range(1, n):
        big = jnp.maximum(big, jnp.abs(M[k][k]))
    tiny = 1e-12 * big
    piv, ok, c = [], None, None
    for k in range(n):
        p = M[k][k]
        good = p > (tiny if c is None else tiny * c)
        ok = good if ok is None else ok & good
        piv.append(p)
        for i in range(k + 1, n):
            for j in range(k + 1, n):
                M[i][j] = p * M[i][j] - M[i][k] * M[k][j]
        c = p if c is None else c * p
    det = piv[-1]
    if n > 2:
        den = piv[0] ** (n - 2)
        for k in range(1, n - 2):
            den = den * piv[k] ** (n - 2 - k)
        det = det / jnp.where(ok, den, 1.0)
    return jnp.where(ok, det, 0.0)
