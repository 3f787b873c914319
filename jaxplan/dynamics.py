"""Arm dynamics on a moving base (SPEC §2.7): the recursive Newton–Euler
inverse dynamics (joint torques and the wrench the arm exerts on the base),
the wrench the base's actuators must supply to move as given, and the
system's momentum.

Conventions.

- Every vector is expressed in the **base body frame** (the chaser's body
  axes, origin at the base's centre of mass, which is the point guidance
  flies). The base frame is the root of the recursion: its motion is given,
  not assumed still, so the same functions serve a free-flying base (moved
  by its actuators) and a free-floating one (moved by the arm).
- ``base_twist`` = [v; ω]: the velocity of the base origin and the base's
  angular velocity; ``base_accel`` = [a; α]: the *classical* acceleration of
  the base origin (r̈, not the spatial acceleration v̇ + … of Featherstone's
  motion vectors) and the angular acceleration ω̇. Both in base axes (6,).
- Link i (1 … N) moves with joint i and carries DH frame i (standard DH,
  ``kinematics``): its mass ``arm.link_mass[i−1]``, its centre of mass
  ``arm.link_com[i−1]`` in frame i, its inertia ``arm.link_inertia[i−1]``
  about that centre, in frame i's axes (the arrays are indexed from 0).
- No gravity (orbit). The LVLH frame's own rotation (mean motion ~1e-3
  rad/s) is left out of the arm's dynamics: its Coriolis and centrifugal
  terms are ~1e-3 of the arm's own at the planner's joint rates, and the
  base's motion in LVLH is what guidance controls.

The recursion (Luh, Walker & Paul 1980; Siciliano et al., *Robotics*, §7.5),
outward for i = 1 … N, with z_{i−1} and o_{i−1} the axis and origin of
joint i and r_i = o_i − o_{i−1} (fixed in link i):

    ω_i = ω_{i−1} + z_{i−1} q̇_i
    ω̇_i = ω̇_{i−1} + z_{i−1} q̈_i + ω_{i−1} × z_{i−1} q̇_i
    a_{o,i} = a_{o,i−1} + ω̇_i × r_i + ω_i × (ω_i × r_i)
    a_{c,i} = a_{o,i} + ω̇_i × s_i + ω_i × (ω_i × s_i),   s_i = c_i − o_i

from the base (ω_0 = ω, a_{o,0} the acceleration of the mount point), and
inward for i = N … 1, with f_i and n_i the force and the moment about
o_{i−1} that link i−1 exerts on link i:

    f_i = m_i a_{c,i} + f_{i+1}
    n_i = I_i ω̇_i + ω_i × I_i ω_i + (c_i − o_{i−1}) × m_i a_{c,i} + n_{i+1} + r_i × f_{i+1}
    τ_i = z_{i−1} · n_i

The arm's wrench on the base is (−f_1, −n_1), about the mount point o_0.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from .kinematics import Arm, link_frames

__all__ = [
    "LinkState",
    "link_states",
    "inverse_dynamics",
    "base_actuation",
    "loads",
    "hold_wrench",
    "momentum",
    "kinetic_energy",
    "rod_links",
    "momentum_matrices",
    "free_floating_twist",
    "FreeFloating",
    "free_floating",
    "BOOM_DENSITY",
    "ROD_RADIUS",
    "HOUSING_MASS",
    "HOUSING_LENGTH",
]

# The inertial model of an arm given by its DH table (``rod_links``), from the
# SSRMS-type 7-DoF arm of Int. J. Aerospace Eng. 2019, art. 2679152, table 2:
# long booms 70 kg, 5 m, diag(0.0875, 145.8, 145.8) kg m², CoM mid-boom, and
# short links (the joint housings) 42.5 kg, 0.5 m, diag(0.885, 0.053, 0.885),
# CoM mid-link. Both are uniform rods of radius 0.05 m: 145.8 = 70·5²/12 and
# 0.885 = 42.5·0.5²/12 (thin-rod transverse moments, as the source writes
# them), 0.0875 = 70·0.05²/2 and 0.053 ≈ 42.5·0.05²/2 (axial).
# Scaled to this arm's 1.8 m booms by s = 1.8/5 = 0.36 at the same section:
# the booms keep their 14 kg/m, a housing weighs 42.5·s = 15.3 kg over
# 0.5·s = 0.18 m.
BOOM_DENSITY = 14.0  # kg/m: 70 kg / 5 m
ROD_RADIUS = 0.05  # m
HOUSING_MASS = 42.5 * 0.36  # kg
HOUSING_LENGTH = 0.5 * 0.36  # m


class LinkState(NamedTuple):
    """The links' motion, base axes: each field (N, 3) (``R``: (N, 3, 3))."""

    R: jax.Array  # orientation of DH frame i
    z: jax.Array  # axis of joint i (z_{i−1})
    o_prev: jax.Array  # origin of joint i (o_{i−1})
    c: jax.Array  # centre of mass
    w: jax.Array  # angular velocity
    dw: jax.Array  # angular acceleration
    v_c: jax.Array  # velocity of the centre of mass
    a_c: jax.Array  # acceleration of the centre of mass
    I: jax.Array  # (N, 3, 3) inertia about the centre of mass, base axes


def _zero6(q):
    return jnp.zeros(6, q.dtype)


def link_states(arm: Arm, q, qd, qdd, base_twist=None, base_accel=None) -> LinkState:
    """The outward recursion of the module docstring: every link's angular
    velocity and acceleration and its centre of mass's position, velocity
    and acceleration, in base axes."""
    base_twist = _zero6(q) if base_twist is None else base_twist
    base_accel = _zero6(q) if base_accel is None else base_accel
    frames, _ = link_frames(arm, jnp.eye(4, dtype=q.dtype), q)
    v, w = base_twist[:3], base_twist[3:]
    a, dw = base_accel[:3], base_accel[3:]
    o = frames[0, :3, 3]
    v_o = v + jnp.cross(w, o)
    a_o = a + jnp.cross(dw, o) + jnp.cross(w, jnp.cross(w, o))
    out = []
    for i in range(arm.n_joints):  # N is static: unrolled
        z, o_prev = frames[i, :3, 2], frames[i, :3, 3]
        R, o_i = frames[i + 1, :3, :3], frames[i + 1, :3, 3]
        wz = z * qd[i]
        dw = dw + z * qdd[i] + jnp.cross(w, wz)
        w = w + wz
        r = o_i - o_prev
        v_o = v_o + jnp.cross(w, r)
        a_o = a_o + jnp.cross(dw, r) + jnp.cross(w, jnp.cross(w, r))
        s = R @ arm.link_com[i]
        v_c = v_o + jnp.cross(w, s)
        a_c = a_o + jnp.cross(dw, s) + jnp.cross(w, jnp.cross(w, s))
        out.append((R, z, o_prev, o_i + s, w, dw, v_c, a_c, R @ arm.link_inertia[i] @ R.T))
    return LinkState(*(jnp.stack(x) for x in zip(*out, strict=True)))


def inverse_dynamics(arm: Arm, q, qd, qdd, base_twist=None, base_accel=None):
    """Joint torques and the arm's wrench on the base (SPEC §2.7).

    Args:
      arm: the arm, with ``link_mass``, ``link_com`` and ``link_inertia``.
      q, qd, qdd: (N,) joint angles, rates and accelerations.
      base_twist, base_accel: (6,) the base's motion (module docstring);
        ``None``: at rest.

    Returns:
      ``(tau, wrench)``: tau (N,) N·m; wrench (6,) = [force; moment about the
      mount point], N and N·m, base axes: what the arm exerts on the base.
    """
    ls = link_states(arm, q, qd, qdd, base_twist, base_accel)
    m = arm.link_mass
    f_next = jnp.zeros(3, q.dtype)
    n_next = jnp.zeros(3, q.dtype)
    o_next = None
    tau = []
    for i in reversed(range(arm.n_joints)):
        ma = m[i] * ls.a_c[i]
        Iw = ls.I[i] @ ls.w[i]
        n = ls.I[i] @ ls.dw[i] + jnp.cross(ls.w[i], Iw) + jnp.cross(ls.c[i] - ls.o_prev[i], ma) + n_next
        if o_next is not None:
            n = n + jnp.cross(o_next - ls.o_prev[i], f_next)
        f_next, n_next, o_next = ma + f_next, n, ls.o_prev[i]
        tau.append(jnp.dot(ls.z[i], n))
    return jnp.stack(tau[::-1]), -jnp.concatenate([f_next, n_next])


def base_actuation(arm: Arm, base_mass, base_inertia, q, qd, qdd, base_twist=None, base_accel=None):
    """The wrench (6,) = [force; moment about the base's centre of mass],
    base axes, that the base's actuators must apply for the base to move as
    given while the arm moves as given: the base's own inertial wrench less
    the arm's wrench on it (``inverse_dynamics``), moved from the mount point
    to the centre of mass. Zero for a free-floating base that moves as
    momentum conservation says."""
    return loads(arm, base_mass, base_inertia, q, qd, qdd, base_twist, base_accel)[1]


def loads(arm: Arm, base_mass, base_inertia, q, qd, qdd, base_twist=None, base_accel=None):
    """``(tau (N,), hold (6,))``: the joint torques and ``base_actuation``'s
    wrench, from one ``inverse_dynamics``."""
    base_twist = _zero6(q) if base_twist is None else base_twist
    base_accel = _zero6(q) if base_accel is None else base_accel
    tau, wr = inverse_dynamics(arm, q, qd, qdd, base_twist, base_accel)
    return tau, hold_wrench(arm, base_mass, base_inertia, wr, base_twist, base_accel)


def hold_wrench(arm: Arm, base_mass, base_inertia, arm_wrench, base_twist, base_accel):
    """``base_actuation`` from the arm's wrench on the base (the second
    output of ``inverse_dynamics`` at the same state): Newton–Euler of the
    base, f = m a − f_arm, n = I ω̇ + ω × I ω − (n_arm + o_0 × f_arm)."""
    o0 = arm.T_mount[:3, 3]
    f_arm, n_arm = arm_wrench[:3], arm_wrench[3:] + jnp.cross(o0, arm_wrench[:3])
    w = base_twist[3:]
    f = base_mass * base_accel[:3] - f_arm
    n = base_inertia @ base_accel[3:] + jnp.cross(w, base_inertia @ w) - n_arm
    return jnp.concatenate([f, n])


def momentum(arm: Arm, base_mass, base_inertia, q, qd, base_twist=None):
    """The system's linear momentum and its angular momentum about the
    system's centre of mass, and that centre, base axes: ``(P (3,), L (3,),
    r_com (3,))``, kg·m/s, kg·m²/s, m."""
    base_twist = _zero6(q) if base_twist is None else base_twist
    ls = link_states(arm, q, qd, jnp.zeros_like(q), base_twist)
    m = arm.link_mass
    M = base_mass + jnp.sum(m)
    r_com = jnp.sum(m[:, None] * ls.c, axis=0) / M  # the base's centre is the origin
    v, w = base_twist[:3], base_twist[3:]
    P = base_mass * v + jnp.sum(m[:, None] * ls.v_c, axis=0)
    L_links = jnp.einsum("nij,nj->i", ls.I, ls.w) + jnp.sum(
        jnp.cross(ls.c - r_com[None], m[:, None] * ls.v_c), axis=0
    )
    L = base_inertia @ w + jnp.cross(-r_com, base_mass * v) + L_links
    return P, L, r_com


def kinetic_energy(arm: Arm, base_mass, base_inertia, q, qd, base_twist=None):
    """The system's kinetic energy, J: ½ Σ (m |v_c|² + ωᵀ I ω) over the base
    and the links (the Lagrangian of the free system: no potential)."""
    base_twist = _zero6(q) if base_twist is None else base_twist
    ls = link_states(arm, q, qd, jnp.zeros_like(q), base_twist)
    v, w = base_twist[:3], base_twist[3:]
    t_links = jnp.sum(arm.link_mass * jnp.sum(ls.v_c * ls.v_c, axis=1)) + jnp.einsum(
        "ni,nij,nj->", ls.w, ls.I, ls.w
    )
    return 0.5 * (base_mass * jnp.dot(v, v) + jnp.dot(w, base_inertia @ w) + t_links)


def _rod_inertia(m, length, u):
    """Inertia (3, 3) of a uniform rod of mass m about its centre, along the
    unit vector u: m L²/12 across it, m r²/2 about it (r = ROD_RADIUS)."""
    uu = np.outer(u, u)
    return m * length**2 / 12.0 * (np.eye(3) - uu) + m * ROD_RADIUS**2 / 2.0 * uu


def rod_links(dh) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The inertial parameters of an arm from its DH table (NumPy; the
    defaults of ``arm.link_mass``, ``arm.link_com``, ``arm.link_inertia``).

    Link i is joint i's housing (``HOUSING_MASS``, a rod of
    ``HOUSING_LENGTH`` along the joint's axis z_{i−1}, centred on its
    origin o_{i−1}) and a boom (``BOOM_DENSITY`` kg/m, a rod from o_{i−1}
    to o_i), both of radius ``ROD_RADIUS`` (the SSRMS-type arm's links,
    scaled: see the constants). In DH frame i, o_{i−1} = (−a, −d sin α,
    −d cos α) and z_{i−1} = (0, sin α, cos α), whatever θ.

    Returns ``(mass (N,), com (N, 3), inertia (N, 3, 3))``: kg, m (frame i),
    kg·m² about the CoM in frame i's axes.
    """
    dh = np.asarray(dh, dtype=float)
    mass, com, inertia = [], [], []
    for d, a, alpha, _ in dh:
        sa, ca = np.sin(alpha), np.cos(alpha)
        p0 = np.array([-a, -d * sa, -d * ca])  # o_{i−1} in frame i
        z = np.array([0.0, sa, ca])
        length = float(np.hypot(a, d))
        m_b = BOOM_DENSITY * length
        parts = [(HOUSING_MASS, p0, _rod_inertia(HOUSING_MASS, HOUSING_LENGTH, z))]
        if length > 0:
            parts.append((m_b, 0.5 * p0, _rod_inertia(m_b, length, -p0 / length)))
        m = sum(pm for pm, _, _ in parts)
        c = sum(pm * pc for pm, pc, _ in parts) / m
        inertia_c = sum(
            pI + pm * (np.dot(pc - c, pc - c) * np.eye(3) - np.outer(pc - c, pc - c)) for pm, pc, pI in parts
        )
        mass.append(m)
        com.append(c)
        inertia.append(inertia_c)
    return np.array(mass), np.array(com), np.array(inertia)


def momentum_matrices(arm: Arm, base_mass, base_inertia, q):
    """The momentum's matrices at θ: ``[P; L] = H_b ξ + H_bm θ̇`` (base axes,
    L about the system's centre of mass; ξ the base twist), H_b (6, 6) and
    H_bm (6, N). ``momentum`` is linear in (ξ, θ̇), so its Jacobians at 0
    are these matrices exactly (forward mode, one pass per column)."""

    def h(xi, qd):
        P, L, _ = momentum(arm, base_mass, base_inertia, q, qd, xi)
        return jnp.concatenate([P, L])

    z6, zn = jnp.zeros(6, q.dtype), jnp.zeros_like(q)
    return jax.jacfwd(h, 0)(z6, zn), jax.jacfwd(h, 1)(z6, zn)


def free_floating_twist(arm: Arm, base_mass, base_inertia, q, qd, h_body):
    """The base twist ξ (6,), base axes, of a free-floating system whose
    momentum is ``h_body`` = [P; L] (base axes, L about the system's centre
    of mass) while the joints move at θ̇: ξ = H_b⁻¹ (h − H_bm θ̇), the
    generalised-Jacobian relation (Umetani & Yoshida 1989; Wilde et al.
    2018, eq. 30 with the momentum kept)."""
    Hb, Hbm = momentum_matrices(arm, base_mass, base_inertia, q)
    return jnp.linalg.solve(Hb, h_body - Hbm @ qd)


class FreeFloating(NamedTuple):
    """The base's motion along a joint trajectory, free-floating: at the end
    of every constant-θ̈ phase of every segment (``t`` (K, P) s, P = 2N + 1
    phases a segment; the last column is the segment's end)."""

    t: jax.Array  # (K, P) s
    r: jax.Array  # (K, P, 3) base position, inertial (LVLH) axes, m
    quat: jax.Array  # (K, P, 4) base attitude, inertial -> base, scalar-last (attitude.dcm)
    twist: jax.Array  # (K, P, 6) base twist [v; ω], base axes
    at: jax.Array | None = None  # (K, M) column of each of ``free_floating``'s ``at`` times


def free_floating(
    arm: Arm, base_mass, base_inertia, t_way, q_way, qd_way, qd_cap, r0, quat0, twist0, substeps=4, at=None
):
    """Integrate the base of a free-floating system (no force, no torque on
    it) along the joint trajectory of the planner's segment profiles
    (``profiles.segment`` between the waypoints ``q_way``, ``qd_way`` at
    ``t_way``, rate cap ``qd_cap``), from the base state (r0, quat0,
    twist0) at t_way[0].

    The momentum of t_way[0] is kept in inertial axes, h = diag(Aᵀ, Aᵀ) h_b,
    and at every instant the base twist is ``free_floating_twist``; the
    base's pose follows ṙ = Aᵀ v, q̇ = ½ Ξ(q) ω (attitude eq. 13). Each
    segment is cut at every joint's switching instants, so that θ(t), θ̇(t)
    are smooth on each piece, and each piece takes ``substeps`` RK4 steps.
    No gravity gradient and no LVLH rotation over the arm phase (a few
    minutes; the base holds an equilibrium of CW at the station). The
    bang-bang profiles only: a jerk-limited trajectory (``arm.qddd_max``)
    is not cut into such pieces.

    ``at`` (M,): local times in [0, T] at which every segment is also cut,
    so that the base's state there is among the outputs (P = 2N + 1 + M
    columns; ``FreeFloating.at`` says which column is which): the planner
    reads the base at its guidance rows."""
    from . import attitude, profiles

    A0 = attitude.dcm(quat0)
    P0, L0, _ = momentum(arm, base_mass, base_inertia, q_way[0], qd_way[0], twist0)
    h_in = jnp.concatenate([A0.T @ P0, A0.T @ L0])
    T = t_way[1] - t_way[0]
    seg = profiles.segment(q_way[:-1], qd_way[:-1], q_way[1:], qd_way[1:], T, qd_cap[None])

    def rhs(y, H, qd):
        """(ẏ, ξ) at pose y with the momentum's matrices H = (H_b, H_bm) of θ."""
        qt = y[3:]
        A = attitude.dcm(qt)
        h_b = jnp.concatenate([A @ h_in[:3], A @ h_in[3:]])
        xi = jnp.linalg.solve(H[0], h_b - H[1] @ qd)  # free_floating_twist, H given
        return jnp.concatenate([A.T @ xi[:3], attitude.quat_rate(qt, xi[3:])]), xi

    def one_segment(y, k):
        s = jax.tree_util.tree_map(lambda x: x[k], seg)
        extra = jnp.zeros((0,), T.dtype) if at is None else jnp.asarray(at, T.dtype)
        cuts = jnp.sort(jnp.concatenate([jnp.zeros(1, T.dtype), s.t1, T - s.t3, T[None], extra]))
        cuts = jnp.clip(cuts, 0.0, T)

        def state(tau):
            """θ̇ and the momentum's matrices at θ, at local time tau (the
            matrices depend on θ only: one computation serves every RK4
            stage at the same instant)."""
            q, qd = profiles.evaluate(s, q_way[k], qd_way[k], q_way[k + 1], qd_way[k + 1], T, tau)[:2]
            return momentum_matrices(arm, base_mass, base_inertia, q), qd

        def piece(y, ab):
            a, b = ab
            h = (b - a) / substeps

            def step(j, carry):
                y, (H1, v1) = carry  # the matrices at t0: the previous step's end
                t0 = a + j * h
                H2, v2 = state(t0 + 0.5 * h)
                H4, v4 = state(t0 + h)
                k1 = rhs(y, H1, v1)[0]
                k2 = rhs(y + 0.5 * h * k1, H2, v2)[0]
                k3 = rhs(y + 0.5 * h * k2, H2, v2)[0]
                k4 = rhs(y + h * k3, H4, v4)[0]
                y = y + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
                return y.at[3:].set(attitude.normalize(y[3:])), (H4, v4)

            y, (Hb, vb) = jax.lax.fori_loop(0, substeps, step, (y, state(a)))
            return y, (t_way[k] + b, y, rhs(y, Hb, vb)[1])

        y, out = jax.lax.scan(piece, y, (cuts[:-1], cuts[1:]))
        # The column ending at each ``at`` time (the last of equal cuts).
        col = jnp.searchsorted(cuts, jnp.clip(extra, 0.0, T), side="right") - 2
        return y, out + (jnp.clip(col, 0, cuts.shape[0] - 2),)

    y0 = jnp.concatenate([r0, quat0])
    _, (t, y, xi, col) = jax.lax.scan(one_segment, y0, jnp.arange(q_way.shape[0] - 1))
    return FreeFloating(t=t, r=y[..., :3], quat=y[..., 3:], twist=xi, at=None if at is None else col)
