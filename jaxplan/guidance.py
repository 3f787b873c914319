"""Adaptive LQR/APF guidance of the chaser base (seed §3.1, SPEC §2.1).

Closed loop, per guidance step ``dt``:

- ``x_e = x − x_d`` with ``x_d = [ᵈr; 0]`` (the station);
- ``u = sat(−K x_e + u_eq + u_APF)``, each component clipped to ±u_MAX
  (eq. 5), held over ``dt`` and propagated exactly by ``cw.discretize``;
- ``u_eq = −(A x_d)[3:]`` cancels the CW acceleration at the station so that
  it is an equilibrium of the closed loop (zero for a station on V-bar,
  the default); without it a radial or cross-track station has a steady
  offset;
- ``K`` is the LQR gain for ``Q = α(d) I₆``, ``R = β(d)/u_MAX² I₃`` of eqs.
  (18)–(21), ``d = ‖r − ᵈr‖`` clamped to [d_min, d0] with d0 the initial
  distance to the station. Q, R and K are recomputed every ``dt_lqr`` and
  held in between. ``adaptive = False`` freezes them at their d = d0 values
  (the fixed-weight baseline).

How K(d) is obtained (``GuidanceGrid.gain_nodes``):

- ``gain_nodes = 0``: a full Riccati solve at t = 0, then ``WARM_ITERS``
  Newton–Kleinman steps warm-started from the previous P at every update
  (the weights change slowly; the previous gain is stabilising because A
  never changes). About 1800 Lyapunov solves per scenario on the default
  horizon: two thirds of the planner's time (issue 6).
- ``gain_nodes = M > 0`` (default 64): gain scheduling. Since d is clamped
  to [d_min, d0], K is a function of d alone over the whole run, so the CARE
  is solved exactly (``TABLE_ITERS`` = 2 Newton–Kleinman steps from a
  second-order extrapolation of the neighbouring node, to ~1e-11) at M nodes
  uniform in ln d, with the exact derivative dK/d(ln d) from the
  implicit-function theorem (one more Lyapunov solve per node, with the last
  step's factorised operator), and K at each update is the cubic Hermite
  interpolant of that table. With Q, R multiples of I the CW problem splits
  into the in-plane 4-state CARE (a 10-unknown Lyapunov operator) and the
  out-of-plane oscillator, solved in closed form: 2M small factorisations
  (128) instead of ~1800 21-unknown solves, a relative error in K of 6e-8 at M = 64, d0 = 300 m
  (``tests/test_guidance.py`` checks it against scipy). K is interpolated rather than P because
  ``K = Bᵀ P / β'`` varies smoothly in ln d while P grows like d.
- ``GuidanceGrid.shared_gain`` (the campaign program's default unless
  ``orbit.n`` is dispersed, issue 24): with Q = αI and R = β'I, P = β' P̃
  where P̃ solves the CARE for Q = ρI, R = I, ρ = α/β', so K = Bᵀ P̃
  depends on the scenario only through ρ (and on n). One table over
  s = ln ρ (``shared_table``: ρ/n⁴ in [e^RHO_LO, e^RHO_HI], 468 nodes at
  ``gain_nodes`` = 64, built as above with dK/ds from
  ``Fᵀ P_s + P_s F = −ρ I``) then serves every scenario and both passes of a
  batch: under ``vmap`` it is computed once, not once per scenario, and K at
  an update is its cubic Hermite interpolant at ln(α(d)/β'(d)) (within
  3e-7 of scipy over u_MAX 1e-5–1 m/s², d_min ≥ 1 cm, d0 ≤ 100 km, GEO to LEO).

The phase ends (``arrived``) at the first step where ``‖r − ᵈr‖ < tol_r``
and ``‖ṙ‖ < tol_v``. The loop keeps running after arrival (station keeping,
same law) so that the base trajectory is defined over the whole horizon;
Δv, the saturation fraction and the arrival time refer to the approach
(before arrival), the keep-out margin to the whole horizon.

The time structure is static: ``GuidanceGrid(n_lqr, steps_per_lqr)`` gives
``n_lqr`` LQR updates of ``steps_per_lqr`` steps each, so
``t_max = n_lqr · steps_per_lqr · dt``. Everything else is a traced number,
so one compiled program serves every scenario of a campaign.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from . import cw, riccati
from ._util import batched_as, strong_dtypes
from .potential import apf_accel, keep_out_h, safe_norm

__all__ = [
    "GuidanceParams",
    "GuidanceGrid",
    "GuidanceResult",
    "make_grid",
    "whole_multiple",
    "weights",
    "GainTable",
    "gain_table",
    "table_gain",
    "shared_table",
    "shared_nodes",
    "discretisation",
    "hermite",
    "rho_table",
    "simulate",
    "simulate_batch",
]


WARM_ITERS = 4
_IN_PLANE = np.array([0, 1, 3, 4])  # x, y, ẋ, ẏ
_OUT_OF_PLANE = np.array([2, 5])  # z, ż
GAIN_NODES = 64
TABLE_ITERS = 2


class GuidanceParams(NamedTuple):
    """Traced inputs of one guidance run (all SI)."""

    n: jax.Array  # () mean motion, rad/s
    u_max: jax.Array  # () F_MAX / m_c, m/s² (eq. 5)
    r0: jax.Array  # (3,) initial base position, LVLH, m
    v0: jax.Array  # (3,) initial base velocity, LVLH, m/s
    station: jax.Array  # (3,) ᵈr, final base position, m
    keep_out: jax.Array  # (3,) keep-out ellipsoid semi-axes, m
    k_p: jax.Array  # () APF gain, 1/s²
    k_h: jax.Array  # () APF ridge width (in units of h)
    d_min: jax.Array  # () lower clamp of d in α, β, m
    dt: jax.Array  # () guidance (ZOH) step, s
    tol_r: jax.Array  # () arrival position tolerance, m
    tol_v: jax.Array  # () arrival velocity tolerance, m/s
    adaptive: jax.Array  # () bool; False: weights frozen at d = d0


class GuidanceGrid(NamedTuple):
    """Static time structure: ``n_lqr`` updates × ``steps_per_lqr`` steps,
    and how the gain is obtained (``gain_nodes``: 0 = a Riccati solve at
    every update, M > 0 = the M-node gain schedule of the module docstring)."""

    n_lqr: int
    steps_per_lqr: int
    gain_nodes: int = GAIN_NODES
    # One table over ln ρ for the orbit (``shared_table``) instead of one
    # over ln d per scenario (``gain_table``). For a batch whose scenarios
    # share the orbit's n it is computed once per batch under ``vmap``; the
    # campaign program turns it on unless ``orbit.n`` is dispersed.
    shared_gain: bool = False

    @property
    def n_steps(self) -> int:
        return self.n_lqr * self.steps_per_lqr


def whole_multiple(a: float, b: float) -> int | None:
    """``a / b`` when it is a whole number ≥ 1 (to 1e-9 relative), else None
    (also when ``b`` is 0 or the ratio overflows: 5 / 1e-320 is inf)."""
    ratio = a / b if b else math.inf
    if not math.isfinite(ratio):
        return None
    k = round(ratio)
    return k if k >= 1 and abs(ratio - k) <= 1e-9 * max(1.0, ratio) else None


def make_grid(dt: float, dt_lqr: float, t_max: float, gain_nodes: int = GAIN_NODES) -> GuidanceGrid:
    """Static grid from seconds. ``dt_lqr`` must be a whole multiple of ``dt``."""
    steps = whole_multiple(dt_lqr, dt)
    if steps is None:
        raise ValueError(f"guidance.dt_lqr = {dt_lqr} is not a whole multiple of guidance.dt = {dt}")
    if gain_nodes != 0 and gain_nodes < 2:
        raise ValueError(f"guidance.gain_nodes = {gain_nodes} must be 0 or >= 2")
    if not math.isfinite(t_max / dt_lqr):
        raise ValueError(f"guidance.t_max = {t_max}: the horizon must be a finite number of steps")
    return GuidanceGrid(
        n_lqr=max(1, math.ceil(t_max / dt_lqr - 1e-9)), steps_per_lqr=steps, gain_nodes=int(gain_nodes)
    )


class GuidanceResult(NamedTuple):
    """Trajectory and metrics of one guidance run.

    ``t``, ``x`` have ``n_steps + 1`` rows (row 0 = initial state); ``u`` has
    ``n_steps`` rows (``u[k]`` held over ``[t_k, t_k+1)``).
    """

    t: jax.Array  # (n_steps+1,) s
    x: jax.Array  # (n_steps+1, 6) LVLH state, m, m/s
    u: jax.Array  # (n_steps, 3) applied (saturated) acceleration, m/s²
    arrived: jax.Array  # () bool
    i_arrival: jax.Array  # () int, state row at arrival (n_steps if never)
    t_arrival: jax.Array  # () s (inf if never)
    delta_v: jax.Array  # () ∫‖u‖₁ dt before arrival, m/s
    delta_v_l2: jax.Array  # () ∫‖u‖₂ dt before arrival, m/s
    min_keep_out_h: jax.Array  # () min of h over the horizon (< 0: collision)
    saturation_frac: jax.Array  # () fraction of approach steps with a clipped component


def weights(d, d0, u_max, d_min):
    """Adaptive weights of eqs. (18)–(21): ``(α, β/u_MAX²)`` at distance d (clamped)."""
    d = jnp.clip(d, d_min, d0)
    alpha = (1.0 + jnp.log(d0 / d)) / d0
    beta = (1.0 + jnp.exp(-d / d0)) * d
    return alpha, beta / u_max**2


def _weights_free(u, d0, u_max):
    """``weights`` at d = e^u without the clamp (smooth, for derivatives)."""
    d = jnp.exp(u)
    return (1.0 + jnp.log(d0 / d)) / d0, (1.0 + jnp.exp(-d / d0)) * d / u_max**2


class GainTable(NamedTuple):
    """The LQR gain scheduled over u = ln d (nodes uniform, descending from ln d0)."""

    u0: jax.Array  # () first node, ln d0
    h: jax.Array  # () node spacing (≤ 0)
    K: jax.Array  # (M, 3, 6) gain at the nodes
    dK: jax.Array  # (M, 3, 6) dK/du at the nodes


def gain_table(A, B, d0, d_min, u_max, nodes: int) -> GainTable:
    """Exact LQR gains of the adaptive weights at ``nodes`` values of ln d in
    [ln d_min, ln d0], with their derivatives (pure, jit/vmap-able).

    ``A``, ``B`` must have the CW structure of ``cw.matrices`` (the in-plane
    states x, y, ẋ, ẏ and the out-of-plane z, ż uncoupled, ``A[5, 2] = −n²``):
    the in-plane 4-state CARE is solved as below and the out-of-plane one in
    closed form; K is zero across the two blocks, as the full solution is.

    The first node (d0) is a full ``riccati.solve_care``; each next one takes
    ``TABLE_ITERS`` Newton–Kleinman steps from ``P + h P_u + h²/2 P_uu`` at
    its neighbour (adjacent nodes differ by (d0/d_min)^(1/(M−1)), 11% at
    M = 64 for 100 m; one step leaves a relative error ~3e-6 in K at the
    nodes, two ~1e-11), and P_u solves the last step's factorised operator. With Q = αI,
    R = β'I, G = BBᵀ/β': ``Fᵀ P_u + P_u F = −(α_u I + (β'_u/β'²) P BBᵀ P)``,
    ``K = Bᵀ P/β'`` and ``K_u = Bᵀ (P_u/β' − P β'_u/β'²)``.
    """
    u_hi = jnp.log(d0)
    u_lo = jnp.log(jnp.minimum(d_min, d0))
    return _care_table(A, B, u_hi, u_lo, nodes, lambda u: _weights_free(u, d0, u_max))


def _care_table(A, B, u_hi, u_lo, nodes: int, qr) -> GainTable:
    """The table of ``gain_table`` and ``rho_table``: the LQR gains for
    Q = a(u)·I, R = b(u)·I at ``nodes`` values of u, uniform from ``u_hi``
    down to ``u_lo``, with dK/du; ``qr(u) = (a, b)``, differentiated by
    ``jax.jvp``. ``A``, ``B`` have the CW structure of ``gain_table``.
    For ``rho_table``'s b = 1 the derivative of b is an array of zeros:
    its terms add exact zeros and its quotients by b are exact, so the
    values are those of the Q = ρI, R = I formulas."""
    h = (u_lo - u_hi) / (nodes - 1)
    us = u_hi + h * jnp.arange(nodes, dtype=A.dtype)
    # With Q and R multiples of I the CW problem splits: the in-plane
    # states (x, y, ẋ, ẏ) and controls (u_x, u_y) form a 4-state CARE, the
    # out-of-plane oscillator (z, ż; u_z) a 2-state one solved in closed form
    # (a 10-unknown Lyapunov operator instead of 21: issue 6).
    A4, B4 = A[_IN_PLANE][:, _IN_PLANE], B[_IN_PLANE][:, :2]
    eye4, eye2 = jnp.eye(4, dtype=A.dtype), jnp.eye(2, dtype=A.dtype)
    G0 = B4 @ B4.T

    def node(carry, xs):
        u, first = xs
        P, P_u, P_u_prev = carry  # converged P and dP/du at the previous node, and the one before
        (a, b), (a_u, b_u) = jax.jvp(qr, (u,), (jnp.ones_like(u),))
        G = G0 / b
        # Second-order extrapolation from the previous node (P_uu from the
        # last two derivatives): an error O(h³) for the Newton steps.
        P = P + h * P_u + (0.5 * h) * (P_u - P_u_prev)
        for _ in range(TABLE_ITERS):
            P, fac = riccati.newton_kleinman_step(A4, G, a * eye4, P)
        # dP/du with the last step's operator (F at the previous iterate, a
        # relative error of that iterate's, ~1e-7: 1e-9 in the interpolated K).
        P_u_new = riccati.lyapunov_sym_solve(fac, -(a_u * eye4 + (b_u / b**2) * (P @ G0 @ P)))
        # (After the first node there is one derivative only: no P_uu term.)
        return (P, P_u_new, jnp.where(first, P_u_new, P_u)), (
            B4.T @ P / b,
            B4.T @ (P_u_new / b - P * (b_u / b**2)),
        )

    a0, b0 = qr(u_hi)
    P0 = riccati.solve_care(A4, B4, a0 * eye4, b0 * eye2)
    Z = jnp.zeros_like(P0)
    _, (K4, dK4) = jax.lax.scan(node, (P0, Z, Z), (us, jnp.arange(nodes) == 0))

    w2 = -A[5, 2]  # n²: z̈ = −n² z + u_z

    def k_z(u):
        # P = [[p1, p2], [p2, p3]] of Aᵀ P + P A − P BBᵀ P/β' + α I = 0,
        # A = [[0, 1], [−n², 0]], B = [0, 1]ᵀ: entry (1, 1) gives
        # p2² + 2n²β' p2 − αβ' = 0 (its positive root, cancellation-free),
        # entry (2, 2) p3 = sqrt(β'(2 p2 + α)); K_z = [p2, p3]/β'.
        a, b = qr(u)
        wb = w2 * b
        p2 = a * b / (wb + jnp.sqrt(wb * wb + a * b))
        return jnp.stack([p2, jnp.sqrt(b * (2.0 * p2 + a))]) / b

    Kz, dKz = jax.vmap(lambda u: jax.jvp(k_z, (u,), (jnp.ones_like(u),)))(us)

    def full(k4, kz):
        return jnp.zeros((nodes, 3, 6), A.dtype).at[:, :2, _IN_PLANE].set(k4).at[:, 2, _OUT_OF_PLANE].set(kz)

    return GainTable(u0=u_hi, h=h, K=full(K4, Kz), dK=full(dK4, dKz))


# The shared gain table (issue 24). With Q = αI and R = β'I the LQR gain
# depends on the weights only through ρ = α/β' (P = β' P̃ with P̃ the CARE
# solution for Q = ρI, R = I, and K = Bᵀ P̃), and on the orbit's n: one table
# over s = ln ρ serves every scenario, and every distance, of an orbit. Its
# range is fixed relative to n⁴: ρ/n⁴ in [e^RHO_LO, e^RHO_HI]. Along a run
# ρ(d) falls from ρ(d_min) <= u_MAX²/d_min² to ρ(d0) = u_MAX²/((1 + e⁻¹) d0²),
# so the range holds u_MAX from 1e-5 to 1 m/s², d_min >= 1 cm, d0 <= 100 km,
# for n from GEO's 7.3e-5 to LEO's 1.2e-3 rad/s; outside it K is the end
# node's (clamped).
RHO_LO = -20.0
RHO_HI = 50.0
RHO_SPACING_64 = 0.15  # node spacing in s at guidance.gain_nodes = 64 (halved at 128, ...)


def shared_nodes(gain_nodes: int) -> int:
    """Node count of the shared table for ``guidance.gain_nodes`` (static)."""
    return 1 + math.ceil((RHO_HI - RHO_LO) / (RHO_SPACING_64 * 64.0 / gain_nodes) - 1e-9)


def rho_table(A, B, s_hi, s_lo, nodes: int) -> GainTable:
    """Exact LQR gains for Q = ρI, R = I at ``nodes`` values of s = ln ρ,
    uniform from ``s_hi`` down to ``s_lo``, with dK/ds (pure, jit/vmap-able;
    unbatched under ``vmap`` when A, i.e. the orbit, is): ``gain_table``'s
    computation (``_care_table``) with Q = e^s·I and R = I, so the in-plane
    CARE by ``TABLE_ITERS`` Newton–Kleinman steps per node from a
    second-order extrapolation of its neighbour (the first node a full
    ``riccati.solve_care``), the out-of-plane one in closed form; from the
    implicit-function theorem, ``Fᵀ P_s + P_s F = −ρ I`` and K_s = Bᵀ P_s."""
    return _care_table(A, B, s_hi, s_lo, nodes, lambda s: (jnp.exp(s), jnp.ones_like(s)))


def shared_table(n, gain_nodes: int) -> GainTable:
    """The orbit's table: ``rho_table`` over ρ/n⁴ in [e^RHO_LO, e^RHO_HI],
    ``shared_nodes(gain_nodes)`` nodes. A function of n alone."""
    s_n = 4.0 * jnp.log(n)
    A, B = cw.matrices(n)
    return rho_table(A, B, s_n + RHO_HI, s_n + RHO_LO, shared_nodes(gain_nodes))


def hermite(tab: GainTable, x):
    """The table's cubic Hermite interpolant at abscissa x (clamped to its range)."""
    M = tab.K.shape[0]
    h = jnp.where(tab.h == 0, -1.0, tab.h)
    x = (x - tab.u0) / h
    j = jnp.clip(jnp.floor(x).astype(jnp.int32), 0, M - 2)
    t = jnp.clip(x - j, 0.0, 1.0)
    t2, t3 = t * t, t * t * t
    return (
        (2 * t3 - 3 * t2 + 1) * tab.K[j]
        + ((t3 - 2 * t2 + t) * tab.h) * tab.dK[j]
        + (3 * t2 - 2 * t3) * tab.K[j + 1]
        + ((t3 - t2) * tab.h) * tab.dK[j + 1]
    )


def table_gain(tab: GainTable, d):
    """K at distance d (clamped to the table's range): cubic Hermite in ln d."""
    return hermite(tab, jnp.log(d))


def discretisation(p: GuidanceParams):
    """``(Ad, Bd)``, the exact discretisation over ``p.dt`` that ``simulate``
    propagates with (``cw.discretize``): for a caller that runs several
    passes of one scenario."""
    return cw.discretize(p.n, p.dt)


def _closed_loop(p: GuidanceParams, grid: GuidanceGrid, table: GainTable | None, disc):
    """The closed loop of ``simulate``: its initial state (batched as the
    scenario's) and one LQR block (``lax.scan`` body: a gain update, then
    ``grid.steps_per_lqr`` steps), shared by ``simulate`` and ``arrival_row``."""
    if table is not None and not grid.gain_nodes:
        raise ValueError("a gain table was passed with guidance.gain_nodes = 0 (no table)")
    A, B = cw.matrices(p.n)
    Ad, Bd = discretisation(p) if disc is None else disc
    x_d = jnp.concatenate([p.station, jnp.zeros(3, p.station.dtype)])
    u_eq = -(A @ x_d)[3:]
    corridor = p.station / safe_norm(p.station)
    d0 = jnp.maximum(safe_norm(p.r0 - p.station), p.d_min)
    eye6, eye3 = jnp.eye(6, dtype=A.dtype), jnp.eye(3, dtype=A.dtype)

    def qr(r):
        d = jnp.where(p.adaptive, safe_norm(r - p.station), d0)
        a, rho = weights(d, d0, p.u_max, p.d_min)
        return a * eye6, rho * eye3

    def step(carry, _):
        x, K, arrived, i_arr, i, dv1, dv2, n_sat, n_app, hmin = carry
        r = x[:3]
        u_raw = -K @ (x - x_d) + u_eq + apf_accel(r, corridor, p.keep_out, p.k_p, p.k_h)
        u = jnp.clip(u_raw, -p.u_max, p.u_max)
        x_next = Ad @ x + Bd @ u
        approach = ~arrived
        dv1 = dv1 + jnp.where(approach, jnp.sum(jnp.abs(u)) * p.dt, 0.0)
        dv2 = dv2 + jnp.where(approach, safe_norm(u) * p.dt, 0.0)
        n_sat = n_sat + jnp.where(approach & jnp.any(jnp.abs(u_raw) > p.u_max), 1, 0)
        n_app = n_app + jnp.where(approach, 1, 0)
        i = i + 1
        hit = (safe_norm(x_next[:3] - p.station) < p.tol_r) & (safe_norm(x_next[3:]) < p.tol_v)
        i_arr = jnp.where(approach & hit, i, i_arr)
        arrived = arrived | hit
        hmin = jnp.minimum(hmin, keep_out_h(x_next[:3], p.keep_out))
        return (x_next, K, arrived, i_arr, i, dv1, dv2, n_sat, n_app, hmin), (x_next, u)

    if grid.gain_nodes and (table is not None or grid.shared_gain):
        tab = shared_table(p.n, grid.gain_nodes) if table is None else table

        def gain(x, P):
            d = jnp.where(p.adaptive, safe_norm(x[:3] - p.station), d0)
            a, b = weights(d, d0, p.u_max, p.d_min)
            return hermite(tab, jnp.log(a / b)), P

        P0 = jnp.zeros((), x_d.dtype)  # unused
    elif grid.gain_nodes:
        tab = gain_table(A, B, d0, p.d_min, p.u_max, grid.gain_nodes)

        def gain(x, P):
            d = jnp.where(p.adaptive, safe_norm(x[:3] - p.station), d0)
            return table_gain(tab, jnp.clip(d, p.d_min, d0)), P

        P0 = jnp.zeros((), x_d.dtype)  # unused
    else:

        def gain(x, P):
            Q, R = qr(x[:3])
            P = riccati.refine_care(A, B, Q, R, P, WARM_ITERS)
            return jnp.linalg.solve(R, B.T @ P), P

        P0 = riccati.solve_care(A, B, *qr(p.r0))

    def lqr_block(carry, _):
        (x, *rest), P = carry
        K, P = gain(x, P)
        inner, out = jax.lax.scan(step, (x, K, *rest[1:]), None, length=grid.steps_per_lqr)
        return (inner, P), out

    x0 = jnp.concatenate([p.r0, p.v0])
    z = jnp.zeros((), x0.dtype)
    zi = jnp.zeros((), jnp.int32)
    carry0 = (
        x0,
        jnp.zeros((3, 6), x0.dtype),
        jnp.zeros((), bool),
        jnp.full((), grid.n_steps, jnp.int32),
        zi,
        z,
        z,
        zi,
        zi,
        keep_out_h(p.r0, p.keep_out),
    )
    # Batched from the start under vmap (x0 is the scenario's): the loops
    # are then batched once, not once per pass of the batching fixpoint.
    state0 = batched_as((carry0, P0), x0)
    return state0, lqr_block


def simulate(
    p: GuidanceParams, grid: GuidanceGrid, table: GainTable | None = None, disc=None
) -> GuidanceResult:
    """Run the adaptive LQR/APF closed loop for one scenario (pure, jit-able).

    ``table``: the orbit's ``shared_table`` when the caller has it (several
    passes of one batch share it); else, with ``grid.shared_gain``, it is
    computed here. ``disc``: ``discretisation(p)`` when the caller has it
    (the same for the passes of a scenario), else computed here."""
    state0, lqr_block = _closed_loop(p, grid, table, disc)
    x0 = jnp.concatenate([p.r0, p.v0])
    (carry, _), (xs, us) = jax.lax.scan(lqr_block, state0, None, length=grid.n_lqr)
    _, _, arrived, i_arr, _, dv1, dv2, n_sat, n_app, hmin = carry
    xs = jnp.concatenate([x0[None], xs.reshape(-1, 6)])
    us = us.reshape(-1, 3)
    t = jnp.arange(grid.n_steps + 1, dtype=x0.dtype) * p.dt
    return GuidanceResult(
        t=t,
        x=xs,
        u=us,
        arrived=arrived,
        i_arrival=i_arr,
        t_arrival=jnp.where(arrived, i_arr * p.dt, jnp.inf),
        delta_v=dv1,
        delta_v_l2=dv2,
        min_keep_out_h=hmin,
        saturation_frac=n_sat / jnp.maximum(n_app, 1),
    )


def arrival_row(p: GuidanceParams, grid: GuidanceGrid, table: GainTable | None = None, disc=None):
    """``simulate(p, grid, table, disc).i_arrival`` (``grid.n_steps`` where
    the base never arrives), computed only as far as the arrival.

    The same LQR blocks as ``simulate``, in a ``while_loop`` that ends with
    the block the base arrives in (or with the horizon) instead of a scan
    over the whole horizon: the steps are the same, so the row is the
    same. Under the scenario ``vmap`` the loop runs until the batch's last
    arrival, the arrived lanes held. For a caller that needs nothing else
    of a pass (the facing station's first pass, ``planner.horizon``): the
    arrivals come in the first third of the default horizon, which also
    holds ``t_max`` for a late one and the arm phase after it (issue 24)."""
    state0, lqr_block = _closed_loop(p, grid, table, disc)

    def more(c):
        ((_, _, arrived, *_), _), b = c
        return jnp.logical_not(arrived) & (b < grid.n_lqr)

    def block(c):
        s, b = c
        s, _ = lqr_block(s, None)
        return s, b + 1

    ((_, _, _, i_arr, *_), _), _ = jax.lax.while_loop(more, block, (state0, jnp.zeros((), jnp.int32)))
    return i_arr


_simulate_batch = jax.jit(jax.vmap(simulate, in_axes=(0, None)), static_argnums=1)


def simulate_batch(p: GuidanceParams, grid: GuidanceGrid) -> GuidanceResult:
    """``vmap(simulate)`` over a leading scenario axis of every params leaf.

    One compiled program per ``grid`` (and batch size): all numbers are
    traced, and the leaves are canonicalised to strong dtypes first.
    """
    return _simulate_batch(strong_dtypes(p), grid)
