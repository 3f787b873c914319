"""Line-of-Sight attitude of the chaser base (seed §3, ref. [3]; SPEC §2.2).

The base body frame is ``[x̂ ŷ ẑ]`` (columns, in LVLH): the boresight x̂
points from the chaser to the target's centre of mass (the LVLH origin);
ẑ is the orbit normal (LVLH z) made orthogonal to x̂; ŷ = ẑ × x̂.

Near-parallel fallback: within ``FALLBACK_DEG`` of the orbit normal the
reference axis blends smoothly (C¹ smoothstep in |x̂·ẑ_LVLH|) toward the
along-track axis, so the frame stays defined when the chaser is directly
above or below the target. By the hairy-ball theorem no continuous choice is
singularity-free over the whole sphere: the blended reference leaves one
pair of antipodal LOS directions, ``x̂ = ±(0, sin 12.77°, cos 12.77°)``, where
the frame is undefined; there every division is guarded, so the result stays
finite (never NaN), but ω is not meaningful. Approaches along those exact
rays are of measure zero.

``ω_Cb`` is the exact time derivative of the frame along the trajectory,
``[ω×] = Ṙ Rᵀ`` with ``Ṙ = (∂R/∂r) ṙ`` by forward-mode autodiff.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from .potential import safe_norm

__all__ = ["los_frame", "los_attitude", "fov_margin", "FALLBACK_DEG"]

FALLBACK_DEG = 15.0
_TINY = 1e-300


def _unit(v):
    return v / jnp.maximum(safe_norm(v), _TINY)


def los_frame(r):
    """LOS frame for a chaser at r (LVLH, m): R (3, 3), base body → LVLH."""
    dtype = r.dtype
    x = _unit(-r)
    ez = jnp.array([0.0, 0.0, 1.0], dtype)
    ey = jnp.array([0.0, 1.0, 0.0], dtype)
    c = jnp.abs(x @ ez)
    c0 = jnp.cos(jnp.deg2rad(FALLBACK_DEG))
    s = jnp.clip((c - c0) / (1.0 - c0), 0.0, 1.0)
    w = s * s * (3.0 - 2.0 * s)
    ref = (1.0 - w) * ez + w * ey
    z = _unit(ref - (ref @ x) * x)
    y = jnp.cross(z, x)
    return jnp.stack([x, y, z], axis=1)


@jax.jit  # traced once under the scenario vmap (see kinematics.py, issue 24)
def los_attitude(r, v):
    """LOS attitude and its exact angular velocity.

    Args:
      r: (3,) chaser base position, LVLH, m.
      v: (3,) its velocity, m/s.

    Returns:
      ``(R, omega)``: R (3, 3) base → LVLH; omega (3,) base angular velocity
      in LVLH, rad/s.
    """
    R, Rdot = jax.jvp(los_frame, (r,), (v,))
    W = Rdot @ R.T
    omega = 0.5 * jnp.array([W[2, 1] - W[1, 2], W[0, 2] - W[2, 0], W[1, 0] - W[0, 1]])
    return R, omega


def fov_margin(R, r, target_radius, fov):
    """Field-of-view margin, rad: ``fov/2 − (∠(x̂, LOS) + asin(radius/‖r‖))``.

    The sensor sits at the base CoM with boresight x̂ = R[:, 0]; the target's
    bounding sphere (radius, m) must lie inside the cone of full angle ``fov``
    (rad). Negative when any part of the sphere is outside the cone (or the
    chaser is inside the sphere).
    """
    dist = safe_norm(r)
    los = _unit(-r)
    # atan2(|a×b|, a·b): well conditioned at small angles, where arccos of
    # a dot product near 1 turns rounding into a ~1e-8 rad error.
    ang = jnp.arctan2(safe_norm(jnp.cross(R[:, 0], los)), R[:, 0] @ los)
    half = jnp.arcsin(jnp.clip(target_radius / jnp.maximum(dist, _TINY), 0.0, 1.0))
    return 0.5 * fov - (ang + half)
