"""Artificial potential field around the target's keep-out zone (seed §3.1).

``U(r) = k_p (‖r‖ − r·ᵈr̂) exp(−|h(r)| / (2 k_h))`` with the keep-out
ellipsoid ``h(r) = Σ (r_i / c_i)² − 1`` (h < 0 inside). The first factor is
zero along the approach corridor ᵈr̂ and grows away from it; the Gaussian
factor peaks on the keep-out surface. ``u_APF = −∇U`` (m/s²), by ``jax.grad``.

Units: r in m, k_p in 1/s² (so ∇U is an acceleration), h and k_h
dimensionless.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

__all__ = ["keep_out_h", "apf_potential", "apf_accel", "safe_norm"]


def safe_norm(v, axis=-1):
    """Euclidean norm with a finite (zero) gradient at v = 0 ("double where")."""
    sq = jnp.sum(v * v, axis=axis)
    nz = sq > 0
    return jnp.where(nz, jnp.sqrt(jnp.where(nz, sq, 1.0)), 0.0)


def keep_out_h(r, semi_axes):
    """Keep-out ellipsoid function ``h(r) = Σ (r_i/c_i)² − 1`` (h < 0 inside)."""
    return jnp.sum((r / semi_axes) ** 2, axis=-1) - 1.0


def apf_potential(r, corridor, semi_axes, k_p, k_h):
    """APF potential U(r) of seed §3.1 (m²/s²).

    Args:
      r: (3,) chaser base position in LVLH, m.
      corridor: (3,) unit vector ᵈr̂ from the target CoM to the station.
      semi_axes: (3,) keep-out ellipsoid semi-axes c_i, m.
      k_p: potential gain, 1/s².
      k_h: width of the Gaussian ridge in units of h (dimensionless).
    """
    h = keep_out_h(r, semi_axes)
    return k_p * (safe_norm(r) - r @ corridor) * jnp.exp(-jnp.abs(h) / (2.0 * k_h))


def apf_accel(r, corridor, semi_axes, k_p, k_h):
    """APF control acceleration ``u_APF = −∇U(r)`` (m/s²), by ``jax.grad``."""
    return -jax.grad(apf_potential)(r, corridor, semi_axes, k_p, k_h)
