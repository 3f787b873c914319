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
  held in between: a full Riccati solve at t = 0, then ``WARM_ITERS``
  Newton–Kleinman steps warm-started from the previous P (the weights change
  slowly; the previous gain is stabilising because A never changes).
  ``adaptive = False`` freezes them at their d = d0 values (the fixed-weight
  baseline).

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

from . import cw, riccati
from ._util import strong_dtypes
from .potential import apf_accel, keep_out_h, safe_norm

__all__ = [
    "GuidanceParams",
    "GuidanceGrid",
    "GuidanceResult",
    "make_grid",
    "whole_multiple",
    "weights",
    "simulate",
    "simulate_batch",
]


WARM_ITERS = 4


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
    """Static time structure: ``n_lqr`` updates × ``steps_per_lqr`` steps."""

    n_lqr: int
    steps_per_lqr: int

    @property
    def n_steps(self) -> int:
        return self.n_lqr * self.steps_per_lqr


def whole_multiple(a: float, b: float) -> int | None:
    """``a / b`` when it is a whole number ≥ 1 (to 1e-9 relative), else None."""
    ratio = a / b
    k = round(ratio)
    return k if k >= 1 and abs(ratio - k) <= 1e-9 * max(1.0, ratio) else None


def make_grid(dt: float, dt_lqr: float, t_max: float) -> GuidanceGrid:
    """Static grid from seconds. ``dt_lqr`` must be a whole multiple of ``dt``."""
    steps = whole_multiple(dt_lqr, dt)
    if steps is None:
        raise ValueError(f"guidance.dt_lqr = {dt_lqr} is not a whole multiple of guidance.dt = {dt}")
    return GuidanceGrid(n_lqr=max(1, math.ceil(t_max / dt_lqr - 1e-9)), steps_per_lqr=steps)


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


def simulate(p: GuidanceParams, grid: GuidanceGrid) -> GuidanceResult:
    """Run the adaptive LQR/APF closed loop for one scenario (pure, jit-able)."""
    A, B = cw.matrices(p.n)
    Ad, Bd = cw.discretize(p.n, p.dt)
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

    def lqr_block(carry, _):
        (x, *rest), P = carry
        Q, R = qr(x[:3])
        P = riccati.refine_care(A, B, Q, R, P, WARM_ITERS)
        K = jnp.linalg.solve(R, B.T @ P)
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
    P0 = riccati.solve_care(A, B, *qr(p.r0))
    (carry, _), (xs, us) = jax.lax.scan(lqr_block, (carry0, P0), None, length=grid.n_lqr)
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


_simulate_batch = jax.jit(jax.vmap(simulate, in_axes=(0, None)), static_argnums=1)


def simulate_batch(p: GuidanceParams, grid: GuidanceGrid) -> GuidanceResult:
    """``vmap(simulate)`` over a leading scenario axis of every params leaf.

    One compiled program per ``grid`` (and batch size): all numbers are
    traced, and the leaves are canonicalised to strong dtypes first.
    """
    return _simulate_batch(strong_dtypes(p), grid)
