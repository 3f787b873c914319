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

import jax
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
    "segment_integral",
    "chain_primitive",
    "evaluate_chain",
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


@jax.jit  # traced once under the scenario vmap (see kinematics.py, issue 24)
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


# Jerk-limited trajectories (issue 23, ``arm.qddd_max``). The
# planner plans a primitive P of minimum-acceleration segments as without
# the limit, but whose last segment ends τ early, at (q_f − v_f τ/2, v_f) at
# t_f − τ; P is at rest at q(t_start) before t_start and coasts at v_f
# after t_f − τ. The arm executes the moving average of P over [t − τ, t]:
#
#   q(t) = (1/τ) ∫_{t−τ}^{t} P,   q̇ = (P(t) − P(t−τ))/τ,   q̈ = (Ṗ(t) − Ṗ(t−τ))/τ,
#   q⃛ = (P̈(t) − P̈(t−τ))/τ,
#
# so q starts at rest at q(t_start), ends exactly at (q_f, v_f) with q̈ = 0
# at t_f, |q̇| ≤ max|Ṗ| and |q̈| ≤ max|P̈| (an average stays within the
# bounds of what it averages), |q⃛| ≤ 2·max|P̈|/τ, and q's range lies within
# P's over [t_start − τ, t_f]. Each bang-bang switch of P becomes a linear
# ramp of q̈ over τ: the trapezoids of q̇ become double-S curves (the FIR
# construction, Biagiotti & Melchiorri 2008, §4.5, on the whole trajectory).
# The planner's reachability is that of P: the goal q_f − v_f τ/2 in the
# remaining time less τ (``planner.params.primitive_goal``).


def segment_integral(seg: Segment, q0, v0, q1, v1, T, t):
    """∫₀ᵗ q of the profile (``evaluate``'s phases, t ∈ [0, T] clipped)."""
    t = jnp.clip(t, 0.0, T)
    a1 = jnp.sign(seg.vp - v0) * seg.a
    a3 = jnp.sign(v1 - seg.vp) * seg.a
    t1, t3 = seg.t1, seg.t3
    tc = T - t3
    x1 = q0 + v0 * t1 + 0.5 * a1 * t1 * t1

    def g1(u):
        return q0 * u + v0 * u * u / 2 + a1 * u**3 / 6

    def f3(r):  # ∫ of the last ramp, written from the end, over r' in [0, r]
        return q1 * r - v1 * r * r / 2 + a3 * r**3 / 6

    i_c = g1(t1)
    i_3 = i_c + x1 * (tc - t1) + seg.vp * (tc - t1) ** 2 / 2
    r = T - t
    in1 = t < t1
    in3 = (r <= t3) & ~in1
    coast = i_c + x1 * (t - t1) + seg.vp * (t - t1) ** 2 / 2
    return jnp.where(in1, g1(t), jnp.where(in3, i_3 + f3(t3) - f3(r), coast))


def chain_primitive(q_way, qd_way, T, tau):
    """The primitive's waypoints and segment durations for the executed
    waypoints ``q_way``, ``qd_way`` (N_int+1, N) at steps T, the last the
    capture state: the same, but the last moved to (q_f − v_f τ/2, v_f) and
    the last segment τ shorter. Returns (q_p, T_seg (N_int,))."""
    q_p = q_way.at[-1].add(-0.5 * tau * qd_way[-1])
    n = q_way.shape[0] - 1
    T_seg = jnp.full((n,), T, q_way.dtype).at[-1].add(-tau)
    return q_p, T_seg


def _primitive_at(q_p, qd_way, T, seg, T_seg, s):
    """The primitive at times s (any shape) from t_start: (piece, ∫ from
    the piece's start, P, Ṗ, P̈). Piece −1 is the rest before 0 (its
    integral taken from 0, so negative), piece j ≥ 0 segment j, the last
    one with the coast at the last rate after its end."""
    n = T_seg.shape[0]
    q0, v0, q1, v1 = q_p[:-1], qd_way[:-1], q_p[1:], qd_way[1:]
    j = jnp.clip(jnp.floor(s / T).astype(jnp.int32), 0, n - 1)
    u = (s - j * T)[..., None]
    Tj = T_seg[j][..., None]
    sj = Segment(*(x[j] for x in seg))
    a0, b0, a1_, b1 = q0[j], v0[j], q1[j], v1[j]
    ui = jnp.clip(u, 0.0, Tj)
    x, xd, xdd = evaluate(sj, a0, b0, a1_, b1, Tj, ui)
    ix = segment_integral(sj, a0, b0, a1_, b1, Tj, ui)
    over = jnp.maximum(u - Tj, 0.0)  # the coast after the last segment (j = n − 1 only)
    coast = over > 0
    ix = ix + a1_ * over + b1 * over * over / 2
    x = jnp.where(coast, a1_ + b1 * over, x)
    xd = jnp.where(coast, b1, xd)
    xdd = jnp.where(coast, 0.0, xdd)
    before = s < 0
    b = before[..., None]
    qs = jnp.expand_dims(q_p[0], tuple(range(s.ndim)))
    return (
        jnp.where(before, -1, j),
        jnp.where(b, qs * s[..., None], ix),
        jnp.where(b, qs, x),
        jnp.where(b, 0.0, xd),
        jnp.where(b, 0.0, xdd),
    )


def evaluate_chain(q_way, qd_way, T, v_cap, tau, s):
    """(q, q̇, q̈, q⃛) of the jerk-limited trajectory at times ``s`` (any
    shape, from t_start; clipped to [0, N_int T]): the moving average over
    τ of the primitive of ``chain_primitive``. Returns arrays s.shape + (N,).

    The window [s − τ, s] (τ < T) lies in one piece or two adjacent ones;
    its integral is taken from the pieces' starts (no running sum over
    the trajectory, whose rounding the difference would amplify)."""
    q_p, T_seg = chain_primitive(q_way, qd_way, T, tau)
    q0, v0, q1, v1 = q_p[:-1], qd_way[:-1], q_p[1:], qd_way[1:]
    Tc = T_seg[:, None]
    seg = segment(q0, v0, q1, v1, Tc, v_cap[None])
    whole = segment_integral(seg, q0, v0, q1, v1, Tc, Tc)  # (N_int, N), each piece's own
    s = jnp.clip(s, 0.0, T * T_seg.shape[0])
    j1, i1, *now = _primitive_at(q_p, qd_way, T, seg, T_seg, s)
    j0, i0, *then = _primitive_at(q_p, qd_way, T, seg, T_seg, s - tau)
    w0 = jnp.where((j0 >= 0)[..., None], whole[jnp.maximum(j0, 0)], 0.0)
    window = i1 - i0 + jnp.where((j0 < j1)[..., None], w0, 0.0)
    return (window / tau,) + tuple((a - b) / tau for a, b in zip(now, then, strict=True))
