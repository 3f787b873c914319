"""Collision distances of the arm (SPEC §2.5, ``ARM_COLLISION``): its links as
capsules against the target's body sphere and against the chaser's cube,
for S configurations at once in structure-of-arrays form (a vector is a
list of (S,) arrays, one per component; see ``kinematics.frames_soa``).
The NOISBPP costs, the capture state and the checks all use these.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from .. import kinematics
from .params import PlanParams


def norm_l(v):
    """``safe_norm`` of a vector given as a list of (S,) arrays."""
    return _root(sum(x * x for x in v))


@jax.jit
def clearances_soa(p: PlanParams, T_base, pts):
    """(target clearance, base clearance) of the arm's link capsules, m, for
    S configurations at once: ``pts`` is the list of the N+2 capsule end
    points (the DH frame origins and the end-effector), each a list of 3
    (S,) arrays in LVLH.

    Target body: a sphere of ``body_radius`` at the LVLH origin, against
    every link axis. Base: the chaser cube (half side ``base_half``, at
    ``T_base``), tested at 5 points along each link beyond the first two
    (which are attached to it)."""
    c_t = None
    R, tb = T_base[:3, :3], T_base[:3, 3]
    for k in range(len(pts) - 1):
        a, b = pts[k], pts[k + 1]
        ab = [b[i] - a[i] for i in range(3)]
        den = sum(x * x for x in ab)
        # A zero-length link (den = 0, a = b): t = 0. 1e-300 is below
        # float32's range, so a float32 cloud takes its smallest normal.
        den = jnp.maximum(den, 1e-300 if den.dtype == jnp.float64 else float(jnp.finfo(den.dtype).tiny))
        t = jnp.clip(-sum(a[i] * ab[i] for i in range(3)) / den, 0.0, 1.0)
        d2 = sum(x * x for x in [a[i] + t * ab[i] for i in range(3)])  # link axis to the centre, squared
        c_t = d2 if c_t is None else jnp.minimum(c_t, d2)
    c_t = _root(c_t)
    # Base: the end points in the base body frame, once each, and the points
    # along a link interpolated there; a link's end is the next one's start,
    # so each link adds s = 0, ¼, ½, ¾ and the last link its end too (25
    # distinct points, 9 rotations; issue 6).
    pts_b = [[sum((pt[i] - tb[i]) * R[i, j] for i in range(3)) for j in range(3)] for pt in pts[2:]]
    box = []
    for k in range(len(pts_b) - 1):
        a_b, b_b = pts_b[k], pts_b[k + 1]
        box += [[a_b[j] + sj * (b_b[j] - a_b[j]) for j in range(3)] for sj in (0.0, 0.25, 0.5, 0.75)]
    box.append(pts_b[-1])
    # A point's signed distance to the cube is sqrt(Σ max(e_j, 0)²) outside
    # and max_j e_j ≤ 0 inside or on it, where one of the two terms is 0.
    # The least over the points is sqrt(least squared outside distance)
    # when every point is outside, the least inside term otherwise; with
    # the square root monotone and correctly rounded, one root of the least
    # square gives the same bits as the least of 25 roots (issue 24).
    out2 = inner = None
    for pt in box:
        ex = [jnp.abs(pt[j]) - p.base_half for j in range(3)]
        o2 = sum(x * x for x in [jnp.maximum(e, 0.0) for e in ex])
        inn = jnp.minimum(jnp.maximum(jnp.maximum(ex[0], ex[1]), ex[2]), 0.0)
        out2 = o2 if out2 is None else jnp.minimum(out2, o2)
        inner = inn if inner is None else jnp.minimum(inner, inn)
    c_b = _root(out2) + inner
    return c_t - p.body_radius - p.link_radius, c_b - p.link_radius


def _root(sq):
    """``norm_l`` of a vector from its squared length (0 at 0, with a
    finite derivative there). The least of the roots is the root of the
    least square: the clearances take one root instead of one a point."""
    nz = sq > 0
    return jnp.where(nz, jnp.sqrt(jnp.where(nz, sq, 1.0)), 0.0)


@jax.jit
def clearances_of_q_soa(p: PlanParams, T_base, q):
    """(target, base) clearances of S configurations q (N, S)."""
    o, _, _, p_ee = kinematics.frames_soa(p.arm, T_base, q)
    return clearances_soa(p, T_base, o + [p_ee])


@jax.jit
def clearance_of_q_soa(p: PlanParams, T_base, q):
    """The least of the two clearances of S configurations q (N, S)."""
    c_t, c_b = clearances_of_q_soa(p, T_base, q)
    return jnp.minimum(c_t, c_b)


@jax.jit
def clearance_and_w_soa(p: PlanParams, T_base, q):
    """(min clearance, manipulability) of S configurations q (N, S)."""
    o, z, _, p_ee = kinematics.frames_soa(p.arm, T_base, q)
    c_t, c_b = clearances_soa(p, T_base, o + [p_ee])
    return jnp.minimum(c_t, c_b), kinematics.manipulability_soa(o, z, p_ee)
