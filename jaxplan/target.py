"""The tumbling target and its grasp frame (SPEC §2.3).

The target's CoM is the LVLH origin. Its attitude q(t) (LVLH → body) and body
rate ω(t) come from ``attitude.propagate``. The grasp frame is fixed in the
body: position ``p_gr`` (m) and orientation ``R_gr`` (grasp → body), both in
body axes. In LVLH:

- ``r_gr = A(q)ᵀ p_gr``;
- orientation ``A(q)ᵀ R_gr`` (grasp → LVLH);
- ``ω_gr = A(q)ᵀ ω`` (body rate expressed in LVLH);
- ``ṙ_gr = ω_gr × r_gr``.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp

from .attitude import dcm

__all__ = ["GraspState", "grasp_state"]


class GraspState(NamedTuple):
    """Grasp frame in LVLH (leading axes batch over time when vmapped)."""

    T: jax.Array  # (4, 4) grasp → LVLH
    v: jax.Array  # (3,) ṙ_gr, m/s
    omega: jax.Array  # (3,) ω_gr, rad/s


@jax.jit  # traced once under the scenario vmap (see kinematics.py, issue 24)
def grasp_state(q, omega, p_gr, R_gr) -> GraspState:
    """Grasp pose and velocity in LVLH from the target state (q, ω)."""
    At = dcm(q).T
    r = At @ p_gr
    w = At @ omega
    T = jnp.eye(4, dtype=r.dtype).at[:3, :3].set(At @ R_gr).at[:3, 3].set(r)
    return GraspState(T=T, v=jnp.cross(w, r), omega=w)
