"""Clohessy–Wiltshire relative dynamics (seed eqs. (9)–(12)).

LVLH axes (SPEC §1): x radial (away from Earth), y along track, z orbit
normal; the origin is the target's centre of mass. State
``x = [x, y, z, ẋ, ẏ, ż]`` in m and m/s, control ``u`` an acceleration in m/s².
"""

from __future__ import annotations

import jax.numpy as jnp
from jax.scipy.linalg import expm

__all__ = ["matrices", "discretize"]


def matrices(n):
    """Continuous-time CW state-space matrices, eqs. (10)–(12).

    Args:
      n: mean motion of the target's circular orbit, rad/s (scalar).

    Returns:
      ``(A, B)`` with shapes (6, 6) and (6, 3): ``ẋ = A x + B u``.
    """
    n = jnp.asarray(n)
    z = jnp.zeros_like(n)
    o = jnp.ones_like(n)
    n2 = n * n
    A = jnp.array(
        [
            [z, z, z, o, z, z],
            [z, z, z, z, o, z],
            [z, z, z, z, z, o],
            [3.0 * n2, z, z, z, 2.0 * n, z],
            [z, z, z, -2.0 * n, z, z],
            [z, z, -n2, z, z, z],
        ]
    )
    B = jnp.concatenate([jnp.zeros((3, 3), A.dtype), jnp.eye(3, dtype=A.dtype)], axis=0)
    return A, B


def discretize(n, dt):
    """Exact zero-order-hold discretisation of the CW model.

    Van Loan's construction: ``expm([[A, B], [0, 0]]·dt) = [[Ad, Bd], [0, I]]``,
    so ``x_{k+1} = Ad x_k + Bd u_k`` is exact for ``u`` held constant over
    ``dt``. ``Ad`` equals the closed-form CW state-transition matrix Φ(dt).

    Args:
      n: mean motion, rad/s (scalar).
      dt: hold interval, s (scalar).

    Returns:
      ``(Ad, Bd)`` with shapes (6, 6) and (6, 3).
    """
    A, B = matrices(n)
    M = jnp.zeros((9, 9), A.dtype)
    M = M.at[:6, :6].set(A).at[:6, 6:].set(B)
    E = expm(M * dt)
    return E[:6, :6], E[:6, 6:]
