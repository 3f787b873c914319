"""Joint segments between waypoints, and the fixed-time reachability of
eqs. (7)-(8): the continuous joint trajectory that the planner builds and
the checks judge.

Each joint is a double integrator, q̈ = u, with |q̇| ≤ V (eq. 7) and
|q̈| ≤ A (eq. 8); the joints are independent, so everything here is
elementwise and broadcasts over joints and samples.

Segment. Between two waypoints (q0, v0) at t and (q1, v1) at t + T a joint
moves on the *minimum-acceleration profile*: among the trajectories that
join the two states in exactly T with |q̇| ≤ v_cap, the one whose peak |q̈|
is least. It has three phases: constant acceleration ±a from v0 to the
coast rate v_p, a coast at v_p, constant acceleration ∓a from v_p to v1
(a "tent" when the coast is empty, a trapezoid when v_p = ±v_cap). So q is
C¹ and piecewise quadratic, q̈ piecewise constant, and the peaks are exact:
|q̇| ≤ max(|v0|, |v1|, |v_p|), |q̈| = a. With X = 2Δq − T(v0 + v1):

  tent:    a = (|X| + sqrt(X² + T²(v1 − v0)²)) / T²,  v_p = (s a T + v0 + v1)/2,  s = sign X;
  capped:  v_p = s·v_cap,  a = ((v_p − v0)² + (v_p − v1)²) / (2 (v_cap T − s Δq))  when |tent v_p| > v_cap.

Reachability (the double-integrator case that Ruckig and Reflexxes solve,
for a fixed duration): the set of trajectories from (q0, v0) to any (q1, v1)
in time T within the limits is convex and the end position is linear in
the trajectory, so the reachable Δq for given end rates is an interval
[reach_min, reach_max], where reach_max is the area under the envelope
min(v0 + A t, v1 + A (T − t), V):

  reach_max(v0, v1, T) = v_p T − ((v_p − v0)² + (v_p − v1)²) / (2A),  v_p = min((v0 + v1 + A T)/2, V),

reach_min(v0, v1) = −reach_max(−v0, −v1), and |v1 − v0| ≤ A T, |v0|, |v1| ≤ V.
reach_max grows with either end rate (and is symmetric in them), so the end
rates w for which a position x is reachable from (q0, v0) in T *and* from
which (q_f, v_f) is reachable in the remaining time R form one interval,
found in closed form by inverting reach_max in its rate argument
(``rate_interval``). The minimum-acceleration profile then exists within
the limits exactly when the reachability test passes: the planner checks a
sample with the test and builds the segment with the profile.
"""

from __future__ import annotations

from typing import NamedTuple

import jax.numpy as jnp

__all__ = [
    "Segment",
    "reach_max",
    "reach_min",
    "reachable",
    "rate_interval",
    "position_interval",
    "segment",
    "evaluate",
    "segment_range",
    "segment_peaks",
    "Smooth",
    "smooth_segment",
    "evaluate_smooth",
    "smooth_peaks",
]


def reach_max(v0, v1, T, v_max, a_max):
    """Largest displacement from rate v0 to rate v1 in time T under
    |q̇| ≤ v_max, |q̈| ≤ a_max (valid where |v1 − v0| ≤ a_max·T), rad."""
    vp = jnp.minimum(0.5 * (v0 + v1 + a_max * T), v_max)
    return vp * T - ((vp - v0) ** 2 + (vp - v1) ** 2) / (2.0 * a_max)


def reach_min(v0, v1, T, v_max, a_max):
    """Smallest displacement (most negative) from v0 to v1 in time T, rad."""
    return -reach_max(-v0, -v1, T, v_max, a_max)


def reachable(dq, v0, v1, T, v_max, a_max):
    """Whether (0, v0) → (dq, v1) in exactly T respects |q̇| ≤ v_max and
    |q̈| ≤ a_max on the whole trajectory (elementwise)."""
    ok_v = (jnp.abs(v0) <= v_max) & (jnp.abs(v1) <= v_max) & (jnp.abs(v1 - v0) <= a_max * T)
    return ok_v & (dq <= reach_max(v0, v1, T, v_max, a_max)) & (dq >= reach_min(v0, v1, T, v_max, a_max))


class _Inverse(NamedTuple):
    """The per-start-rate constants of ``_least_rate`` (computed once per step,
    applied to a whole cloud of displacements)."""

    v0: jnp.ndarray
    w_lo: jnp.ndarray
    w_hi: jnp.ndarray
    d_lo: jnp.ndarray
    d_hi: jnp.ndarray
    d_c: jnp.ndarray
    c: jnp.ndarray
    T: jnp.ndarray
    v_max: jnp.ndarray
    a_max: jnp.ndarray


def _inverse(v0, T, v_max, a_max) -> _Inverse:
    w_lo = jnp.maximum(-v_max, v0 - a_max * T)
    w_hi = jnp.minimum(v_max, v0 + a_max * T)
    w_c = jnp.clip(2.0 * v_max - v0 - a_max * T, w_lo, w_hi)  # envelope apex reaches v_max here
    return _Inverse(
        v0=v0,
        w_lo=w_lo,
        w_hi=w_hi,
        d_lo=reach_max(v0, w_lo, T, v_max, a_max),
        d_hi=reach_max(v0, w_hi, T, v_max, a_max),
        d_c=reach_max(v0, w_c, T, v_max, a_max),
        c=v0 + a_max * T,
        T=T,
        v_max=v_max,
        a_max=a_max,
    )


def _least_rate(k: _Inverse, y):
    """Least end rate w with reach_max(v0, w, T) ≥ y; +inf when none is.

    reach_max is increasing in w on [w_lo, w_hi]: a quadratic below the rate
    w_c at which the envelope's apex reaches v_max, another above it."""
    A, V = k.a_max, k.v_max
    w_tent = k.c - jnp.sqrt(jnp.maximum(2.0 * k.c * k.c - 2.0 * k.v0 * k.v0 - 4.0 * A * y, 0.0))
    w_cap = V - jnp.sqrt(jnp.maximum(2.0 * A * (V * k.T - y) - (V - k.v0) ** 2, 0.0))
    w = jnp.clip(jnp.where(y <= k.d_c, w_tent, w_cap), k.w_lo, k.w_hi)
    w = jnp.where(y <= k.d_lo, k.w_lo, w)
    return jnp.where(y > k.d_hi, jnp.inf, w)


class RateInterval(NamedTuple):
    """Constants of ``rate_interval`` for one step (see ``rate_interval_fn``)."""

    fwd_up: _Inverse
    fwd_dn: _Inverse
    bwd_up: _Inverse
    bwd_dn: _Inverse
    q0: jnp.ndarray
    q_f: jnp.ndarray


def rate_interval_fn(q0, v0, T, q_f, v_f, R, v_max, a_max) -> RateInterval:
    """Precompute ``rate_interval`` for a fixed start (q0, v0), segment T,
    goal (q_f, v_f) and remaining time R; ``apply_rate_interval`` then takes
    any cloud of positions x."""
    return RateInterval(
        fwd_up=_inverse(v0, T, v_max, a_max),
        fwd_dn=_inverse(-v0, T, v_max, a_max),
        bwd_up=_inverse(v_f, R, v_max, a_max),
        bwd_dn=_inverse(-v_f, R, v_max, a_max),
        q0=q0,
        q_f=q_f,
    )


def apply_rate_interval(k: RateInterval, x):
    """(lo, hi): the end rates w such that (q0, v0) → (x, w) in T and
    (x, w) → (q_f, v_f) in R are both within the limits; lo > hi when no
    rate is (x is then not a reachable waypoint)."""
    a1 = _least_rate(k.fwd_up, x - k.q0)  # reach_max(v0, w, T) ≥ x − q0
    b1 = -_least_rate(k.fwd_dn, k.q0 - x)  # reach_min(v0, w, T) ≤ x − q0
    a2 = _least_rate(k.bwd_up, k.q_f - x)  # reach_max(w, v_f, R) ≥ q_f − x (symmetric in the rates)
    b2 = -_least_rate(k.bwd_dn, x - k.q_f)  # reach_min(w, v_f, R) ≤ q_f − x
    return jnp.maximum(a1, a2), jnp.minimum(b1, b2)


def rate_interval(q0, v0, x, T, q_f, v_f, R, v_max, a_max):
    """``apply_rate_interval`` in one call (elementwise)."""
    return apply_rate_interval(rate_interval_fn(q0, v0, T, q_f, v_f, R, v_max, a_max), x)


def position_interval(q0, v0, T, q_f, v_f, R, v_max, a_max):
    """An interval that holds every reachable waypoint position x (the
    intersection of the forward and the backward reachable positions over
    all rates; a superset of the exact set, used as a sampling box)."""
    w_hi_f = jnp.minimum(v_max, v0 + a_max * T)
    w_lo_f = jnp.maximum(-v_max, v0 - a_max * T)
    w_hi_b = jnp.minimum(v_max, v_f + a_max * R)
    w_lo_b = jnp.maximum(-v_max, v_f - a_max * R)
    lo = jnp.maximum(
        q0 + reach_min(v0, w_lo_f, T, v_max, a_max), q_f - reach_max(v_f, w_hi_b, R, v_max, a_max)
    )
    hi = jnp.minimum(
        q0 + reach_max(v0, w_hi_f, T, v_max, a_max), q_f - reach_min(v_f, w_lo_b, R, v_max, a_max)
    )
    return lo, hi


class Segment(NamedTuple):
    """Minimum-acceleration profile of one segment (per joint)."""

    a: jnp.ndarray  # acceleration magnitude of the two ramps, rad/s²
    vp: jnp.ndarray  # coast rate, rad/s
    t1: jnp.ndarray  # duration of the first ramp, s
    t3: jnp.ndarray  # duration of the last ramp, s


def segment(q0, v0, q1, v1, T, v_cap) -> Segment:
    """The minimum-acceleration profile from (q0, v0) to (q1, v1) in T with
    |q̇| ≤ v_cap (see the module docstring). Where no profile keeps the cap
    (the segment is infeasible), the uncapped tent is returned, so that the
    checks see its true peaks; it is always finite."""
    dq, sig, dl = q1 - q0, v0 + v1, v1 - v0
    X = 2.0 * dq - T * sig
    s = jnp.where(X >= 0, 1.0, -1.0)
    a_tent = (jnp.abs(X) + jnp.sqrt(X * X + T * T * dl * dl)) / (T * T)
    vp_tent = 0.5 * (s * a_tent * T + sig)
    vc = s * v_cap
    den = v_cap * T - s * dq
    a_cap = ((vc - v0) ** 2 + (vc - v1) ** 2) / (2.0 * jnp.where(den > 0, den, 1.0))
    use_cap = (jnp.abs(vp_tent) > v_cap) & (den > 0) & (jnp.abs(v0) <= v_cap) & (jnp.abs(v1) <= v_cap)
    a = jnp.where(use_cap, a_cap, a_tent)
    vp = jnp.where(use_cap, vc, vp_tent)
    a_s = jnp.where(a > 0, a, 1.0)
    t1 = jnp.where(a > 0, jnp.abs(vp - v0) / a_s, 0.0)
    t3 = jnp.where(a > 0, jnp.abs(v1 - vp) / a_s, 0.0)
    t1 = jnp.clip(t1, 0.0, T)
    t3 = jnp.clip(t3, 0.0, T - t1)
    return Segment(a=a, vp=vp, t1=t1, t3=t3)


def evaluate(seg: Segment, q0, v0, q1, v1, T, tau):
    """(q, q̇, q̈) of the profile at local time tau ∈ [0, T] (clipped).

    The first ramp and the coast are written from the start, the last ramp
    from the end, so both waypoints are met to rounding."""
    tau = jnp.clip(tau, 0.0, T)
    a1 = jnp.sign(seg.vp - v0) * seg.a
    a3 = jnp.sign(v1 - seg.vp) * seg.a
    r = T - tau
    q_ramp1 = q0 + v0 * tau + 0.5 * a1 * tau * tau
    q_coast = q0 + v0 * seg.t1 + 0.5 * a1 * seg.t1 * seg.t1 + seg.vp * (tau - seg.t1)
    q_ramp3 = q1 - v1 * r + 0.5 * a3 * r * r
    in1 = tau < seg.t1
    in3 = (r <= seg.t3) & ~in1
    q = jnp.where(in1, q_ramp1, jnp.where(in3, q_ramp3, q_coast))
    qd = jnp.where(in1, v0 + a1 * tau, jnp.where(in3, v1 - a3 * r, seg.vp))
    qdd = jnp.where(in1, a1, jnp.where(in3, a3, 0.0))
    return q, qd, qdd


def segment_range(seg: Segment, q0, v0, q1, v1, T):
    """Exact (min, max) of q over the segment: at an end, or where q̇ = 0
    inside a ramp (the coast has constant q̇)."""
    a1 = jnp.sign(seg.vp - v0) * seg.a
    a3 = jnp.sign(v1 - seg.vp) * seg.a
    a1s = jnp.where(a1 != 0, a1, 1.0)
    a3s = jnp.where(a3 != 0, a3, 1.0)
    ta = jnp.where(a1 != 0, -v0 / a1s, -1.0)  # q̇ = 0 in the first ramp
    rb = jnp.where(a3 != 0, v1 / a3s, -1.0)  # q̇ = 0 in the last ramp, time before the end
    ok_a = (ta > 0) & (ta < seg.t1)
    ok_b = (rb > 0) & (rb < seg.t3)
    qa = evaluate(seg, q0, v0, q1, v1, T, jnp.where(ok_a, ta, 0.0))[0]
    qb = evaluate(seg, q0, v0, q1, v1, T, jnp.where(ok_b, T - rb, T))[0]
    lo = jnp.minimum(jnp.minimum(q0, q1), jnp.minimum(qa, qb))
    hi = jnp.maximum(jnp.maximum(q0, q1), jnp.maximum(qa, qb))
    return lo, hi


def segment_peaks(seg: Segment, v0, v1):
    """Exact peaks (|q̇|, |q̈|) over the segment."""
    vpk = jnp.maximum(jnp.maximum(jnp.abs(v0), jnp.abs(v1)), jnp.abs(seg.vp))
    apk = jnp.where(seg.t1 + seg.t3 > 0, seg.a, 0.0)
    return vpk, apk


# Jerk-limited segments (issue 23, ``arm.qddd_max``; not yet used by the planner).
#
# A moving average over a window τ of a trajectory p(t) bounds the jerk of
# the average by 2·max|p̈|/τ, and keeps |q̇| ≤ max|ṗ| and |q̈| ≤ max|p̈| (an
# average of values within a bound stays within it) — the FIR-filter
# construction of jerk-limited profiles (Biagiotti & Melchiorri, *Trajectory
# Planning for Automatic Machines and Robots*, 2008, §4.5). With p the
# minimum-acceleration profile from (q0 + v0 τ/2, v0) to (q1 − v1 τ/2, v1) in
# T − τ, extended by its end rates outside [0, T − τ], the average over
# [t − τ, t] is at (q0, v0) with q̈ = 0 at t = 0 and at (q1, v1) with q̈ = 0 at
# T, exactly; so consecutive segments join with a continuous acceleration,
# and eqs. (7)–(8) hold whenever the primitive is reachable (``reachable``
# with Δq − τ(v0 + v1)/2 in T − τ), with the jerk ≤ 2A/τ. τ = 2A/J for a jerk
# limit J.


class Smooth(NamedTuple):
    """A jerk-limited segment: its primitive profile on [0, T − τ]."""

    seg: Segment  # the primitive's minimum-acceleration profile
    q0: jnp.ndarray  # primitive start, q0 + v0 τ/2
    q1: jnp.ndarray  # primitive end, q1 − v1 τ/2
    T: jnp.ndarray  # primitive duration, T − τ
    tau: jnp.ndarray  # averaging window, s


def smooth_segment(q0, v0, q1, v1, T, v_cap, tau) -> Smooth:
    """The jerk-limited segment from (q0, v0, q̈ = 0) to (q1, v1, q̈ = 0) in T
    (see above); ``tau`` < T, elementwise."""
    q0p, q1p = q0 + 0.5 * v0 * tau, q1 - 0.5 * v1 * tau
    return Smooth(segment(q0p, v0, q1p, v1, T - tau, v_cap), q0p, q1p, T - tau, tau)


def _primitive(sm: Smooth, v0, v1, t):
    """(∫₀ᵗ p, p, ṗ, p̈) of the primitive extended by its end rates."""
    seg, Tp = sm.seg, sm.T
    a1 = jnp.sign(seg.vp - v0) * seg.a
    a3 = jnp.sign(v1 - seg.vp) * seg.a
    t1, t3 = seg.t1, seg.t3
    tc = Tp - t3
    x1 = sm.q0 + v0 * t1 + 0.5 * a1 * t1 * t1
    xc = x1 + seg.vp * (tc - t1)
    i1 = sm.q0 * t1 + v0 * t1**2 / 2 + a1 * t1**3 / 6
    i2 = i1 + x1 * (tc - t1) + seg.vp * (tc - t1) ** 2 / 2
    i3 = i2 + xc * t3 + seg.vp * t3**2 / 2 + a3 * t3**3 / 6

    def poly(x, v, a, u):
        return x * u + v * u * u / 2 + a * u**3 / 6, x + v * u + a * u * u / 2, v + a * u

    z = jnp.zeros_like(t)
    before = poly(sm.q0, v0, 0.0, t)
    ramp1 = poly(sm.q0, v0, a1, t)
    coast = poly(x1, seg.vp, 0.0, t - t1)
    ramp3 = poly(xc, seg.vp, a3, t - tc)
    after = poly(sm.q1, v1, 0.0, t - Tp)
    conds = [t < 0, t < t1, t < tc, t < Tp]
    P = jnp.select(conds, [before[0], ramp1[0], i1 + coast[0], i2 + ramp3[0]], i3 + after[0])
    p = jnp.select(conds, [before[1], ramp1[1], coast[1], ramp3[1]], after[1])
    pd = jnp.select(conds, [before[2], ramp1[2], coast[2], ramp3[2]], after[2])
    pdd = jnp.select(conds, [z, z + a1, z, z + a3], z)
    return P, p, pd, pdd


def evaluate_smooth(sm: Smooth, v0, v1, t):
    """(q, q̇, q̈, jerk) of the jerk-limited segment at local time t ∈ [0, T]:
    the averages over [t − τ, t] of the primitive's (p, ṗ, p̈, and its jumps)."""
    t = jnp.clip(t, 0.0, sm.T + sm.tau)
    now, then = _primitive(sm, v0, v1, t), _primitive(sm, v0, v1, t - sm.tau)
    return tuple((a - b) / sm.tau for a, b in zip(now, then, strict=True))


def smooth_peaks(sm: Smooth, v0, v1):
    """Bounds on (|q̇|, |q̈|, |jerk|) over the segment: the primitive's rate and
    acceleration peaks (an average stays within them) and 2·a/τ."""
    vpk, apk = segment_peaks(sm.seg, v0, v1)
    return vpk, apk, 2.0 * apk / sm.tau
