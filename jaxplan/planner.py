"""NOISBPP joint planner, inverse kinematics of the last segment, and the
outcome of one capture scenario (seed §3.2 Algorithm 1; SPEC §2.4–2.5).

One scenario, end to end, is the pure function ``plan(params, key, static)``:

1. the target's tumble (``attitude.propagate``) on the guidance time grid,
   and the grasp frame; the station facing the grasp's path (below);
2. adaptive LQR/APF guidance to the station (``guidance.simulate``), then
   station keeping; the LOS attitude gives the base pose at every step;
3. the capture instant t_f: by default the instant of the window that
   minimises the distance from the grasp point to the arm's shoulder; the
   arm starts moving at ``t_start = t_f − N_int·Δt_int``;
4. NOISBPP on ``t_1 … t_{N_int}``: at each step, N_S configurations drawn in
   the reachable box (eqs. 6, 8), scored, the best kept; then N_S velocities
   (eq. 7), scored with the cubic Hermite segment that reaches them;
5. the last segment: damped-least-squares IK to the grasp frame at t_f with
   the base pose at t_f, the joint rates ``θ̇ = J_m⁺(Ẋ_gr − J_Cb Ẋ_Cb)``, and
   the Hermite segment to them;
6. the checks of every failure mode of SPEC §2.5 on the whole trajectory.

Time grid. Everything lives on the guidance step ``dt``: ``Δt_int`` and the
window are whole multiples of it (checked when the scenario is built), so the
base and target states at the planner's instants are exact samples, not
interpolations.

Station (``PlanParams.face_grasp``, scenario key ``guidance.station_mode``):
the target's tumble does not depend on the chaser, so it is propagated
first; in ``"facing"`` mode (default) the base holds ``‖guidance.station‖``
from the target along the direction the grasp point faces most often
(``select_station``), so that the grasp comes round in front of the arm;
``"fixed"`` holds at ``guidance.station`` as given. Over issue 3's
dispersions a fixed V-bar station brings the grasp within the arm's reach in
only ~90% of the scenarios, which caps the capture rate.

Sampling (``static.sampling``):

- ``"uniform"``: the seed's plain algorithm, every sample uniform in the box;
- ``"guided"`` (default): the seed's "optimal-guided" exploration made
  explicit, plus the feasibility rules the plain algorithm lacks:

  * half the configuration samples are Gaussian around the weighted
    damped-least-squares step that reduces the pose error at t_k (joint
    motion weighted ``1/(1 − ρ²)`` toward a limit, ``_limit_weights``), and
    half the velocity samples around the velocity that tracks the grasp
    frame;
  * the pose cost aims at a pre-grasp point ``standoff·(1 − k/N_int)``
    metres out along the grasp frame's approach axis;
  * configurations stay in the eq. (8) box, narrowed to a mean rate of at
    most ``RATE_FILL``·θ̇_MAX over the segment and kept ``θ̇_MAX·Δt_int/4``
    inside the joint limits (the overshoot of a cubic between waypoints);
  * the clearance is scored at the waypoint, at the segment's midpoint and
    where the arm would stop braking at θ̈_MAX from the rate it arrives with
    (the planner is greedy: a waypoint that is clear but heading into the
    body at speed is not safe);
  * velocities are drawn in the exact set for which the Hermite segment
    respects θ̈_MAX (``_feasible_velocity_box``) and from which every joint
    can still stop before its limit; a segment that leaves the joint limits
    (exact extremum of its cubic, ``_hermite_range``) is penalised by
    ``LIMIT_PENALTY`` per rad, and its midpoint clearance is scored.

The IK of the last segment uses the same joint weighting and freezes a joint
that sits at a limit and is pushed outward (joint clamping).

Cost weights grow toward t_f as ``(k/N_int)^growth`` for the pose and
end-effector-velocity terms (the seed's trade-off between exploration early
and convergence late).
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp

from . import attitude, guidance, kinematics, los
from ._util import strong_dtypes
from .potential import safe_norm
from .target import grasp_state

__all__ = [
    "FAILURE_MODES",
    "SERIOUS",
    "MINOR",
    "Weights",
    "PlanParams",
    "PlanStatic",
    "Outcome",
    "plan",
    "plan_with_guidance",
    "plan_trace",
    "Trace",
    "plan_batch",
    "select_station",
    "sample_segments",
    "hermite",
    "orientation_error",
    "ik_dls",
]

# Failure taxonomy of SPEC §2.5: name -> (bit, serious?)
FAILURE_MODES = {
    "BASE_TIMEOUT": (1 << 0, True),
    "KEEP_OUT": (1 << 1, True),
    "ARM_COLLISION": (1 << 2, True),
    "IK_FAILED": (1 << 3, True),
    "CAPTURE_MISS": (1 << 4, True),
    "JOINT_LIMIT": (1 << 5, True),
    "NONFINITE": (1 << 6, True),
    "JOINT_RATE": (1 << 7, False),
    "JOINT_ACCEL": (1 << 8, False),
    "NEAR_SINGULAR": (1 << 9, False),
    "FOV_LOST": (1 << 10, False),
}
SERIOUS = sum(b for b, s in FAILURE_MODES.values() if s)
MINOR = sum(b for b, s in FAILURE_MODES.values() if not s)


class Weights(NamedTuple):
    """Cost weights of NOISBPP (dimensionless multipliers of normalised terms)."""

    position: jax.Array  # per m of end-effector position error
    orientation: jax.Array  # per rad of orientation error
    joint_limit: jax.Array  # joint-limit proximity
    manipulability: jax.Array  # singularity avoidance, on w_min / w
    clearance: jax.Array  # proximity of the arm to the target body
    velocity: jax.Array  # end-effector twist error (m/s and rad/s)
    velocity_limit: jax.Array  # joint-rate-limit proximity
    acceleration: jax.Array  # peak |θ̈| of the Hermite segment / θ̈_MAX
    growth: jax.Array  # exponent of the growth toward t_f


class PlanParams(NamedTuple):
    """Traced inputs of one scenario (a pytree; batch over leading axes)."""

    guidance: guidance.GuidanceParams
    arm: kinematics.Arm
    q0: jax.Array  # (N,) initial joint angles, rad
    inertia: jax.Array  # (3, 3) target inertia, kg m²
    tq0: jax.Array  # (4,) target initial attitude (LVLH -> body)
    omega0: jax.Array  # (3,) target initial body rate, rad/s
    grasp_p: jax.Array  # (3,) grasp point in body axes, m
    grasp_R: jax.Array  # (3, 3) grasp frame -> body
    target_radius: jax.Array  # () bounding sphere (FoV), m
    body_radius: jax.Array  # () collision sphere of the target body, m
    base_half: jax.Array  # () half side of the cubic chaser body, m
    link_radius: jax.Array  # () capsule radius of the arm's links, m
    fov: jax.Array  # () full sensor cone angle, rad
    t_max: jax.Array  # () guidance time limit, s
    dt_int: jax.Array  # () Δt_int, s (a multiple of guidance dt)
    window: jax.Array  # (2,) capture window after the earliest instant, s
    fixed_tf: jax.Array  # () bool: t_f = earliest + window[0]
    face_grasp: jax.Array  # () bool: station chosen on the grasp point's path (``select_station``)
    weights: Weights
    ik_damping: jax.Array  # () DLS damping λ
    standoff: jax.Array  # () pre-grasp stand-off at t_start (guided mode), m
    w_min: jax.Array  # () NEAR_SINGULAR threshold on manipulability
    tol_position: jax.Array  # m
    tol_attitude: jax.Array  # rad
    tol_velocity: jax.Array  # m/s
    tol_rate: jax.Array  # rad/s


class PlanStatic(NamedTuple):
    """Static structure (hashable): shapes, iteration counts, method choices."""

    grid: guidance.GuidanceGrid  # guidance horizon incl. the capture phase
    n_samples: int  # N_S
    n_int: int  # N_int
    max_steps_int: int  # largest Δt_int / dt the horizon allows
    n_window: int  # candidate capture instants (window / dt + 1)
    ik_iters: int
    sampling: str = "guided"  # "guided" | "uniform"
    substeps: int = 8  # samples per segment for the trajectory checks
    record: bool = False  # keep the sample clouds (``plan_trace``)


class Trace(NamedTuple):
    """The NOISBPP sample clouds of one scenario, steps k = 2 .. N_int."""

    t: jax.Array  # (N_int-1,) s
    ee_samples: jax.Array  # (N_int-1, N_S, 3) end-effector position of each configuration sample, LVLH
    config_cost: jax.Array  # (N_int-1, N_S) its cost (the arg-min is the waypoint)
    aim: jax.Array  # (N_int-1, 3) the point the pose cost aims at (pre-grasp in guided mode)


class Outcome(NamedTuple):
    """Fixed-shape result of one scenario: metrics, failure bits, trajectory."""

    success: jax.Array
    failures: jax.Array  # int32 bitmask of FAILURE_MODES
    delta_v: jax.Array
    t_arrival: jax.Array
    t_capture: jax.Array
    pos_error: jax.Array
    att_error_deg: jax.Array
    vel_error: jax.Array
    rate_error_deg_s: jax.Array
    min_manipulability: jax.Array
    peak_qd_frac: jax.Array
    peak_qdd_frac: jax.Array
    min_keep_out_h: jax.Array
    min_clearance: jax.Array
    fov_margin_deg: jax.Array
    ik_iters: jax.Array
    ik_residual: jax.Array
    saturation_frac: jax.Array
    # Trajectory (waypoints; the Hermite segments between them are exact).
    t_way: jax.Array  # (N_int+1,) s
    q_way: jax.Array  # (N_int+1, N) rad
    qd_way: jax.Array  # (N_int+1, N) rad/s
    ee_way: jax.Array  # (N_int+1, 3) end-effector position, LVLH, m
    grasp_way: jax.Array  # (N_int+1, 3) grasp point, LVLH, m
    base_way: jax.Array  # (N_int+1, 3) base position, LVLH, m
    base_vel_way: jax.Array  # (N_int+1, 3) base velocity, LVLH, m/s
    station: jax.Array  # (3,) the station the base held, LVLH, m


def hermite(q0, v0, q1, v1, T, s):
    """Cubic Hermite segment at normalised time s ∈ [0, 1]: (q, q̇, q̈)."""
    s2, s3 = s * s, s * s * s
    h00, h10, h01, h11 = 2 * s3 - 3 * s2 + 1, s3 - 2 * s2 + s, -2 * s3 + 3 * s2, s3 - s2
    q = h00 * q0 + h10 * T * v0 + h01 * q1 + h11 * T * v1
    dh00, dh10, dh01, dh11 = 6 * s2 - 6 * s, 3 * s2 - 4 * s + 1, -6 * s2 + 6 * s, 3 * s2 - 2 * s
    qd = (dh00 * q0 + dh01 * q1) / T + dh10 * v0 + dh11 * v1
    ddh00, ddh10, ddh01, ddh11 = 12 * s - 6, 6 * s - 4, -12 * s + 6, 6 * s - 2
    qdd = (ddh00 * q0 + ddh01 * q1) / T**2 + (ddh10 * v0 + ddh11 * v1) / T
    return q, qd, qdd


def sample_segments(q_way, qd_way, T, substeps: int):
    """Joint angles and rates along the Hermite segments between waypoints.

    ``substeps`` samples per segment (static) plus the last waypoint:
    returns ``(q, qd)`` of shape (n_segments*substeps + 1, N).
    """
    s = jnp.linspace(0.0, 1.0, substeps + 1, dtype=q_way.dtype)[:-1]
    seg = jax.vmap(
        lambda a, va, b, vb: jax.vmap(lambda s: hermite(a, va, b, vb, T, s)[:2])(s),
        in_axes=(0, 0, 0, 0),
    )(q_way[:-1], qd_way[:-1], q_way[1:], qd_way[1:])
    n = q_way.shape[-1]
    q = jnp.concatenate([seg[0].reshape(-1, n), q_way[-1:]])
    qd = jnp.concatenate([seg[1].reshape(-1, n), qd_way[-1:]])
    return q, qd


def _hermite_peaks(q0, v0, q1, v1, T):
    """Exact per-joint peaks of |q̇| and |q̈| on a cubic Hermite segment.

    q̈ is linear in time (peak at an end); q̇ is quadratic (peak at an end or
    at its vertex, when that lies inside the segment).
    """
    a0 = 6 * (q1 - q0) / T**2 - (4 * v0 + 2 * v1) / T
    a1 = -6 * (q1 - q0) / T**2 + (2 * v0 + 4 * v1) / T
    jerk = (a1 - a0) / T
    safe = jnp.abs(jerk) > 1e-300
    tv = jnp.where(safe, -a0 / jnp.where(safe, jerk, 1.0), -1.0)
    inside = (tv > 0) & (tv < T)
    v_vertex = v0 + a0 * tv + 0.5 * jerk * tv * tv
    vpk = jnp.maximum(jnp.maximum(jnp.abs(v0), jnp.abs(v1)), jnp.where(inside, jnp.abs(v_vertex), 0.0))
    return vpk, jnp.maximum(jnp.abs(a0), jnp.abs(a1))


def _hermite_range(q0, v0, q1, v1, T):
    """Exact per-joint (min, max) of q on a cubic Hermite segment.

    q̇(s) = a s² + b s + c on s ∈ [0, 1]; q is extreme at an end or at a root
    of q̇ inside the segment.
    """
    dq = (q0 - q1) / T
    a = 6.0 * dq + 3.0 * v0 + 3.0 * v1
    b = -6.0 * dq - 4.0 * v0 - 2.0 * v1
    c = v0
    disc = b * b - 4.0 * a * c
    sq = jnp.sqrt(jnp.maximum(disc, 0.0))
    lin = jnp.abs(a) < 1e-12 * (jnp.abs(b) + jnp.abs(c) + 1e-300)
    a_s = jnp.where(lin, 1.0, a)
    b_s = jnp.where(jnp.abs(b) > 1e-300, b, 1.0)
    r1 = jnp.where(lin, -c / b_s, (-b + sq) / (2.0 * a_s))
    r2 = jnp.where(lin, -c / b_s, (-b - sq) / (2.0 * a_s))
    ok = (disc >= 0) | lin
    r1 = jnp.where(ok, jnp.clip(r1, 0.0, 1.0), 0.0)
    r2 = jnp.where(ok, jnp.clip(r2, 0.0, 1.0), 0.0)
    q_r1 = hermite(q0, v0, q1, v1, T, r1)[0]
    q_r2 = hermite(q0, v0, q1, v1, T, r2)[0]
    lo = jnp.minimum(jnp.minimum(q0, q1), jnp.minimum(q_r1, q_r2))
    hi = jnp.maximum(jnp.maximum(q0, q1), jnp.maximum(q_r1, q_r2))
    return lo, hi


def _feasible_velocity_box(q0, v0, q1, T, a_max, v_max):
    """End velocities v1 for which the Hermite segment keeps |q̈| ≤ a_max.

    q̈ is linear in time, so the bound holds everywhere iff it holds at both
    ends; each end gives an interval for v1, and their intersection is never
    empty when q1 lies in the eq. (8) box (|q1 − q0 − v0 T| ≤ a_max T²/4).
    Intersected with ±v_max (eq. 7); if that empties it (v0 near the rate
    limit), the nearest point of ±v_max is used.
    """
    c = 6.0 * (q1 - q0) / T
    lo = jnp.maximum((c - 4.0 * v0 - a_max * T) / 2.0, (c - 2.0 * v0 - a_max * T) / 4.0)
    hi = jnp.minimum((c - 4.0 * v0 + a_max * T) / 2.0, (c - 2.0 * v0 + a_max * T) / 4.0)
    lo_c, hi_c = jnp.clip(lo, -v_max, v_max), jnp.clip(hi, -v_max, v_max)
    empty = lo_c > hi_c
    mid = jnp.clip(0.5 * (lo + hi), -v_max, v_max)
    return jnp.where(empty, mid, lo_c), jnp.where(empty, mid, hi_c)


def orientation_error(Ra, Rb):
    """Angle between two rotation matrices, rad; stable near 0 (chordal form)."""
    c = safe_norm((Ra - Rb).reshape(-1)) / (2.0 * jnp.sqrt(2.0))
    return 2.0 * jnp.arcsin(jnp.clip(c, 0.0, 1.0))


def _pose_error(T_ee, T_d):
    """6-vector error [r_d − r_ee; ½ vee(R_d R_eeᵀ − R_ee R_dᵀ)] (LVLH)."""
    W = T_d[:3, :3] @ T_ee[:3, :3].T
    e_o = 0.5 * jnp.array([W[2, 1] - W[1, 2], W[0, 2] - W[2, 0], W[1, 0] - W[0, 1]])
    return jnp.concatenate([T_d[:3, 3] - T_ee[:3, 3], e_o])


def _dls(J, e, lam, w=None):
    """Damped least squares ``W⁻¹Jᵀ (J W⁻¹Jᵀ + λ² I)⁻¹ e``.

    ``w`` (per joint, ≥ 1) weights the joint motion (weighted least norm):
    a large weight makes a joint move less. ``None``: W = I.
    """
    Jw = J if w is None else J / w[None, :]
    JJt = Jw @ J.T + lam**2 * jnp.eye(J.shape[0], dtype=J.dtype)
    return Jw.T @ jnp.linalg.solve(JJt, e)


def _limit_weights(q, q_min, q_max):
    """Joint weights ``1 / (1 − ρ²)``, ρ = (q − mid)/half-range, for ``_dls``:
    1 at mid-range, growing without bound toward a limit, so that the
    redundant joints take the motion away from a joint near its limit
    (weighted-least-norm joint-limit avoidance, after Chan & Dubey 1995)."""
    rho = (q - 0.5 * (q_max + q_min)) / (0.5 * (q_max - q_min))
    return 1.0 / jnp.maximum(1.0 - rho * rho, 1e-3)


def ik_dls(arm, T_base, T_d, q_init, lam, iters: int, tol_pos, tol_att):
    """Damped-least-squares IK to the frame T_d with the base at T_base.

    Fixed iteration count (static); each step is limited to 0.2 rad and kept
    inside the joint limits. Returns ``(q, converged, iters_used, residual)``,
    with the residual ``‖e_pos‖ + ‖e_att‖`` (m + rad) and ``iters_used`` the
    first iteration at which the tolerances (tol_pos m, tol_att rad) held.
    """

    def err(q):
        T = kinematics.forward(arm, T_base, q)
        return _pose_error(T, T_d), T

    def body(i, carry):
        q, first = carry
        e, T = err(q)
        ok = (safe_norm(e[:3]) < tol_pos) & (orientation_error(T[:3, :3], T_d[:3, :3]) < tol_att)
        first = jnp.where(ok & (first < 0), i, first)
        Jm = kinematics.jacobian(arm, T_base, q)[:, 6:]
        w = _limit_weights(q, arm.q_min, arm.q_max)
        dq = _dls(Jm, e, lam, w)
        # Joint clamping: a joint at a limit that the step pushes outward is
        # frozen (its column removed) and the step recomputed, so that the
        # redundant joints take over instead of the solver stalling there.
        blocked = ((q >= arm.q_max - 1e-9) & (dq > 0)) | ((q <= arm.q_min + 1e-9) & (dq < 0))
        dq = jnp.where(blocked, 0.0, _dls(jnp.where(blocked[None], 0.0, Jm), e, lam, w))
        dq = dq * jnp.minimum(1.0, 0.2 / jnp.maximum(jnp.max(jnp.abs(dq)), 1e-300))
        q = jnp.clip(q + dq, arm.q_min, arm.q_max)
        return q, first

    q, first = jax.lax.fori_loop(0, iters, body, (q_init, jnp.asarray(-1, jnp.int32)))
    e, T = err(q)
    att = orientation_error(T[:3, :3], T_d[:3, :3])
    pos = safe_norm(e[:3])
    converged = (pos < tol_pos) & (att < tol_att)
    first = jnp.where(converged & (first < 0), iters, first)
    return q, converged, jnp.where(converged, first, iters), pos + att


# Structure-of-arrays forms for the sample clouds: a vector is a list of
# (S,) arrays, one per component (see kinematics.frames_soa).


def _norm_l(v):
    """``safe_norm`` of a vector given as a list of (S,) arrays."""
    sq = sum(x * x for x in v)
    nz = sq > 0
    return jnp.where(nz, jnp.sqrt(jnp.where(nz, sq, 1.0)), 0.0)


def _orientation_error_soa(R, R_d):
    """``orientation_error`` of S rotations (3×3 lists of (S,)) to one R_d (3, 3)."""
    c = _norm_l([R[i][j] - R_d[i, j] for i in range(3) for j in range(3)]) / (2.0 * jnp.sqrt(2.0))
    return 2.0 * jnp.arcsin(jnp.clip(c, 0.0, 1.0))


@jax.jit
def _clearances_soa(p: PlanParams, T_base, pts):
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
        den = jnp.maximum(sum(x * x for x in ab), 1e-300)
        t = jnp.clip(-sum(a[i] * ab[i] for i in range(3)) / den, 0.0, 1.0)
        d = _norm_l([a[i] + t * ab[i] for i in range(3)])  # link axis to the target's centre
        c_t = d if c_t is None else jnp.minimum(c_t, d)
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
    c_b = None
    for pt in box:
        ex = [jnp.abs(pt[j]) - p.base_half for j in range(3)]
        d_box = _norm_l([jnp.maximum(e, 0.0) for e in ex]) + jnp.minimum(
            jnp.maximum(jnp.maximum(ex[0], ex[1]), ex[2]), 0.0
        )
        c_b = d_box if c_b is None else jnp.minimum(c_b, d_box)
    return c_t - p.body_radius - p.link_radius, c_b - p.link_radius


@jax.jit
def _clearances_of_q_soa(p: PlanParams, T_base, q):
    """(target, base) clearances of S configurations q (N, S)."""
    o, _, _, p_ee = kinematics.frames_soa(p.arm, T_base, q)
    return _clearances_soa(p, T_base, o + [p_ee])


def _uniform(key, shape, dtype):
    """U[0, 1) draws at float32 resolution (2^-23), returned in ``dtype``.

    The sample clouds need no finer grid than 1e-7 of their box, and
    XLA's CPU threefry costs ~8 ns per 32-bit word: a float64 draw takes two
    words, a float32 one one (issue 6)."""
    return jax.random.uniform(key, shape, dtype=jnp.float32).astype(dtype)


def _normal(key, shape, dtype):
    """Standard normal draws made in float32 (one random word each, and a
    float32 erfinv, 8x cheaper than float64's), returned in ``dtype``."""
    return jax.random.normal(key, shape, dtype=jnp.float32).astype(dtype)


def _stack_rows(a, b):
    """``concatenate([a, b])`` as two in-place updates of one buffer, which
    XLA materialises: a concatenate would be fused into the cost of the
    cloud and its random draws re-evaluated at every use (1.8x slower
    velocity cost, issue 6)."""
    out = jnp.zeros((a.shape[0] + b.shape[0],) + a.shape[1:], a.dtype)
    return out.at[: a.shape[0]].set(a).at[a.shape[0] :].set(b)


# The two NOISBPP cost functions score a whole cloud of S samples at once,
# the samples on the last axis (structure of arrays: every per-sample scalar
# is its own (S,) array, so XLA fuses each stage into one loop over the
# samples; several times faster than vmap of the per-sample form, issue 6).
# ``guided`` (static) adds the terms of the guided mode. Module-level and
# pure, so that benchmarks/bench.py can time them as loop-free kernels.


def _col(v):
    return v[:, None]  # (N,) → (N, 1), against (N, S)


def config_cost(p: PlanParams, dt_int, guided: bool, q, q_prev, qd_prev, Tb, T_aim, wgrow):
    """Cost of S configuration samples ``q`` (N, S) at one step: pose error to
    ``T_aim`` (weighted by ``wgrow``), joint-limit proximity, manipulability,
    clearance (guided: also at the segment's midpoint and braking point)."""
    arm, W, col = p.arm, p.weights, _col
    half_range = 0.5 * (arm.q_max - arm.q_min)
    mid = 0.5 * (arm.q_max + arm.q_min)
    o, z, R_ee, p_ee = kinematics.frames_soa(arm, Tb, q)  # q: (N, S)
    e_pos = _norm_l([T_aim[i, 3] - p_ee[i] for i in range(3)])
    e_att = _orientation_error_soa(R_ee, T_aim[:3, :3])
    jl = jnp.sum(((q - col(mid)) / col(half_range)) ** 8, axis=0)
    wq = kinematics.manipulability_soa(o, z, p_ee)
    sing = p.w_min / jnp.maximum(wq, 1e-12)
    c_t, c_b = _clearances_soa(p, Tb, o + [p_ee])
    clear = jnp.minimum(c_t, c_b)
    if guided:
        # Also at the middle of the segment, where the links sweep, and
        # where the arm would stop from the rate it arrives with (a
        # constant-acceleration estimate), braking at θ̈_MAX: the planner
        # is greedy, so a waypoint that is clear but heading into the
        # body at speed is not a safe one.
        v_end = jnp.clip(2.0 * (q - col(q_prev)) / dt_int - col(qd_prev), -col(arm.qd_max), col(arm.qd_max))
        q_more = jnp.stack([0.5 * (q + col(q_prev)), q + v_end * jnp.abs(v_end) / (2.0 * col(arm.qdd_max))])
        # A loop over the two clouds, not two inline calls: each cloud is
        # then a materialised array that the loop body's FK reads. Inline,
        # XLA's CPU backend fuses both FKs and their inputs into the cost
        # and re-evaluates the inputs at every use: 4x slower, and 100x
        # once ``sincos`` is inlined (issue 6).
        more = jax.lax.map(lambda qq: jnp.minimum(*_clearances_of_q_soa(p, Tb, qq)), q_more)
        clear = jnp.minimum(clear, jnp.min(more, axis=0))
    clear = jnp.exp(-clear / 0.1)
    return (
        wgrow * (W.position * e_pos + W.orientation * e_att)
        + W.joint_limit * jl
        + W.manipulability * sing
        + W.clearance * clear
    )


def velocity_cost(
    p: PlanParams, dt_int, guided: bool, qd, q_prev, qd_prev, q_k, Jm, Jb, xb, twist_gr, wgrow, Tb
):
    """Cost of S velocity samples ``qd`` (N, S) at the waypoint ``q_k``:
    end-effector twist error, joint-rate proximity, peak acceleration of the
    Hermite segment (guided: its excursion past the joint limits and the
    clearance at its midpoint)."""
    arm, W, col = p.arm, p.weights, _col
    lo_lim, hi_lim = arm.q_min, arm.q_max
    N = qd.shape[0]
    # qd: (N, S). J_m q̇ as N broadcast multiply-adds per row.
    base_tw = Jb @ xb - twist_gr
    e_v = _norm_l([base_tw[r] + sum(Jm[r, k] * qd[k] for k in range(N)) for r in range(6)])
    vl = jnp.sum((qd / col(arm.qd_max)) ** 8, axis=0)
    q0, v0, q1 = col(q_prev), col(qd_prev), col(q_k)
    _, apk = _hermite_peaks(q0, v0, q1, qd, dt_int)
    acc = jnp.max(apk / col(arm.qdd_max), axis=0)
    cost = wgrow * W.velocity * e_v + W.velocity_limit * vl + W.acceleration * acc**2
    if guided:
        # The segment itself must stay inside the joint limits (its cubic
        # can overshoot the waypoints): a steep penalty on the excess.
        s_lo, s_hi = _hermite_range(q0, v0, q1, qd, dt_int)
        excess = jnp.maximum(col(lo_lim) - s_lo, 0.0) + jnp.maximum(s_hi - col(hi_lim), 0.0)
        cost = cost + LIMIT_PENALTY * jnp.sum(excess, axis=0)
        # Clearance at the segment's true midpoint, which v1 shapes.
        q_mid = hermite(q0, v0, q1, qd, dt_int, 0.5)[0]
        c_t, c_b = _clearances_of_q_soa(p, Tb, q_mid)
        cost = cost + W.clearance * jnp.exp(-jnp.minimum(c_t, c_b) / 0.1)
    return cost


def _base_pose(x):
    """Base transform (4×4) and twist [ṙ; ω] (LVLH) from a CW state row."""
    R, w = los.los_attitude(x[:3], x[3:])
    T = jnp.eye(4, dtype=x.dtype).at[:3, :3].set(R).at[:3, 3].set(x[:3])
    return T, jnp.concatenate([x[3:], w])


RATE_FILL = 0.75  # guided mode: largest mean joint rate over a segment, fraction of θ̇_MAX
LIMIT_PENALTY = 1e3  # guided mode: cost per rad of a Hermite segment beyond a joint limit
STATION_STRIDE = 10  # guidance steps between candidate station directions
STATION_CONE_DEG = 20.0  # a grasp direction within this angle counts as "facing"


def select_station(r_grasp, station):
    """Station facing the grasp point's path: ``‖station‖`` along the grasp
    direction that the grasp point visits most often over the horizon.

    The target's tumble is known before the approach (it is estimated during
    the inspection phase), so the chaser can choose where on the stand-off
    sphere to hold. Candidates are the grasp directions ``r̂_gr(t)`` every
    ``STATION_STRIDE`` steps; each is scored by the fraction of the horizon
    during which the grasp direction lies within ``STATION_CONE_DEG`` of it,
    and the best is kept (ties: the earliest). For a precessing target every
    point of the grasp's cone scores the same and the grasp passes in front
    of the arm once per precession period; for a grasp near the spin axis it
    stays in front all the time.

    Args:
      r_grasp: (n, 3) grasp-point positions in LVLH over the horizon, m.
      station: (3,) configured station; only its norm is used.
    """
    u = r_grasp / jnp.maximum(safe_norm(r_grasp)[:, None], 1e-12)
    cand = u[::STATION_STRIDE]
    cos_cone = jnp.cos(jnp.deg2rad(STATION_CONE_DEG))
    # The horizon in two halves, in a loop: each half's (candidates × steps)
    # comparison is then reduced as it is made, instead of XLA materialising
    # the whole int matrix for a tree reduction (1.4× faster, issue 6). A
    # zero row pads an odd horizon; it is never within the cone.
    half = -(-u.shape[0] // 2)
    uT = jnp.pad(u, ((0, 2 * half - u.shape[0]), (0, 0))).T.reshape(3, 2, half).transpose(1, 0, 2)
    cT = cand.T

    def count(b):
        # Three broadcast multiply-adds, not a dot: a contraction of length 3
        # is a poor batched matrix product (10× slower under vmap on a CPU).
        cos_uc = sum(cT[j][:, None] * b[j][None, :] for j in range(3))
        return jnp.sum(cos_uc > cos_cone, axis=1, dtype=jnp.int32)  # an int count: 2× faster

    score = jnp.sum(jax.lax.map(count, uT), axis=0)  # steps within the cone
    return safe_norm(station) * cand[jnp.argmax(score)]


def plan(p: PlanParams, key, static: PlanStatic) -> Outcome:
    """Plan and check one capture scenario (pure; never raises on physics)."""
    return plan_with_guidance(p, key, static)[0]


def plan_with_guidance(p: PlanParams, key, static: PlanStatic):
    """``plan``, also returning the ``GuidanceResult`` (the base's full path).

    Under ``jit``, ``plan`` drops the long guidance history; this variant keeps
    it for the figures of a single scenario.
    """
    g = p.guidance
    dt = g.dt
    n_total = static.grid.n_steps
    W = p.weights
    N = p.q0.shape[-1]

    # 1. Target tumble on the guidance grid and the grasp frame at every step
    # (it does not depend on the chaser).
    tq, tw = attitude.propagate(p.inertia, p.tq0, p.omega0, dt, n_total)
    # Only the grasp point's position is needed at every step (station
    # choice); the full grasp state and base pose are built at the few steps
    # the planner reads (issue 6: the whole-horizon arrays were a tenth of
    # the planner's time).
    r_grasp_all = jax.vmap(lambda q: jnp.sum(attitude.dcm(q) * p.grasp_p[:, None], axis=0))(tq)

    # 2. Guidance (with station keeping over the whole horizon) to the
    # configured station, or to the one facing the grasp point's path.
    station = jnp.where(p.face_grasp, select_station(r_grasp_all, g.station), g.station)
    g = g._replace(station=station)
    gres = guidance.simulate(g, static.grid)
    xs = gres.x
    i_arr = jnp.minimum(gres.i_arrival, n_total)

    def grasp_at(i):
        i = jnp.clip(i, 0, n_total)
        return grasp_state(tq[i], tw[i], p.grasp_p, p.grasp_R)

    def base_at(i):
        return _base_pose(xs[jnp.clip(i, 0, n_total)])

    # 3. Capture instant.
    m = jnp.maximum(jnp.round(p.dt_int / dt).astype(jnp.int32), 1)
    m = jnp.minimum(m, static.max_steps_int)
    dt_int = m * dt
    i_lo = i_arr + static.n_int * m + jnp.round(p.window[0] / dt).astype(jnp.int32)
    n_win = jnp.clip(jnp.round((p.window[1] - p.window[0]) / dt).astype(jnp.int32) + 1, 1, static.n_window)
    cand = i_lo + jnp.arange(static.n_window, dtype=jnp.int32)

    def shoulder_dist(i):
        Tb, _ = base_at(i)
        T0 = Tb @ p.arm.T_mount
        sh = T0[:3, 3] + p.arm.d[0] * T0[:3, 2]  # joint-2 centre on the joint-1 axis
        return safe_norm(grasp_at(i).T[:3, 3] - sh)

    dist = jax.vmap(shoulder_dist)(cand)
    dist = jnp.where(jnp.arange(static.n_window) < n_win, dist, jnp.inf)
    i_f = jnp.where(p.fixed_tf, i_lo, cand[jnp.argmin(dist)])
    i_start = i_f - static.n_int * m
    idx = i_start + m * jnp.arange(static.n_int + 1, dtype=jnp.int32)  # t_1 .. t_{N_int+1}

    # 4. NOISBPP over k = 2 .. N_int (indices 1 .. N_int-1 of idx).
    arm = p.arm
    lo_lim, hi_lim = arm.q_min, arm.q_max
    half_range = 0.5 * (hi_lim - lo_lim)
    n_s = static.n_samples
    n_guided = n_s // 2 if static.sampling == "guided" else 0

    def step(carry, xs_k):
        q, qd = carry
        k, i_k, key_k = xs_k
        wgrow = (k / static.n_int) ** W.growth
        Tb, xb = base_at(i_k)
        gr = grasp_at(i_k)
        twist_gr = jnp.concatenate([gr.v, gr.omega])
        T_aim = gr.T
        if n_guided:
            # Pre-grasp: aim at a point standing off along the approach axis
            # (out of the target), the stand-off shrinking to 0 at t_f, so the
            # hand comes in from outside instead of through the body.
            off = p.standoff * (1.0 - k / static.n_int)
            T_aim = T_aim.at[:3, 3].add(-off * gr.T[:3, 2])
        T = dt_int
        # Sampling box, eqs. (6)-(8).
        reach = 0.25 * arm.qdd_max * T * T
        if n_guided:
            # Waypoints keep a margin from the limits that covers the
            # overshoot of a Hermite segment between them (≈ θ̇_MAX·Δt_int/4).
            margin = jnp.minimum(0.25 * arm.qd_max * T, 0.25 * half_range)
            b_lo, b_hi = lo_lim + margin, hi_lim - margin
        else:
            b_lo, b_hi = lo_lim, hi_lim
        q_lo = jnp.clip(q + qd * T - reach, b_lo, b_hi)
        q_hi = jnp.clip(q + qd * T + reach, b_lo, b_hi)
        if n_guided:
            # Mean rate over the segment ≤ RATE_FILL·θ̇_MAX: a cubic's rate
            # peaks inside the segment (≈ 1.5·mean − ¼ of the end rates).
            q_lo = jnp.clip(q_lo, q - RATE_FILL * arm.qd_max * T, q + RATE_FILL * arm.qd_max * T)
            q_hi = jnp.clip(q_hi, q - RATE_FILL * arm.qd_max * T, q + RATE_FILL * arm.qd_max * T)
        q_lo, q_hi = jnp.minimum(q_lo, q_hi), jnp.maximum(q_lo, q_hi)
        v_lo = jnp.clip(qd - arm.qdd_max * T, -arm.qd_max, arm.qd_max)
        v_hi = jnp.clip(qd + arm.qdd_max * T, -arm.qd_max, arm.qd_max)
        k1, k2, k3, k4 = jax.random.split(key_k, 4)
        qs = q_lo[None] + (q_hi - q_lo)[None] * _uniform(k1, (n_s - n_guided, N), q.dtype)
        if n_guided:
            T_ee = kinematics.forward(arm, Tb, q + qd * T)
            Jm0 = kinematics.jacobian(arm, Tb, q + qd * T)[:, 6:]
            q_pred = q + qd * T
            w_pred = _limit_weights(q_pred, lo_lim, hi_lim)
            q_aim = q_pred + _dls(Jm0, _pose_error(T_ee, T_aim), p.ik_damping, w_pred)
            sig = 0.25 * (q_hi - q_lo) + 1e-9
            gq = q_aim[None] + sig[None] * _normal(k3, (n_guided, N), q.dtype)
            gq = jnp.clip(gq, q_lo[None], q_hi[None])
            qs = _stack_rows(gq, qs)
        cq = config_cost(p, dt_int, bool(n_guided), qs.T, q, qd, Tb, T_aim, wgrow)
        cq = jnp.where(jnp.isfinite(cq), cq, jnp.inf)
        q_k = qs[jnp.argmin(cq)]
        Jfull = kinematics.jacobian(arm, Tb, q_k)
        Jb, Jm = Jfull[:, :6], Jfull[:, 6:]
        if n_guided:
            v_lo, v_hi = _feasible_velocity_box(q, qd, q_k, T, arm.qdd_max, arm.qd_max)
            # A joint must be able to stop before its limit at θ̈_MAX.
            v_stop_hi = jnp.sqrt(2.0 * arm.qdd_max * jnp.maximum(hi_lim - q_k, 0.0))
            v_stop_lo = -jnp.sqrt(2.0 * arm.qdd_max * jnp.maximum(q_k - lo_lim, 0.0))
            v_hi = jnp.maximum(jnp.minimum(v_hi, v_stop_hi), v_lo)
            v_lo = jnp.minimum(jnp.maximum(v_lo, v_stop_lo), v_hi)
        vs = v_lo[None] + (v_hi - v_lo)[None] * _uniform(k2, (n_s - n_guided, N), q.dtype)
        if n_guided:
            v_aim = _dls(Jm, twist_gr - Jb @ xb, p.ik_damping, _limit_weights(q_k, lo_lim, hi_lim))
            sv = 0.25 * (v_hi - v_lo) + 1e-12
            gv = v_aim[None] + sv[None] * _normal(k4, (n_guided, N), q.dtype)
            gv = jnp.clip(gv, v_lo[None], v_hi[None])
            vs = _stack_rows(gv, vs)
        cv = velocity_cost(p, dt_int, bool(n_guided), vs.T, q, qd, q_k, Jm, Jb, xb, twist_gr, wgrow, Tb)
        cv = jnp.where(jnp.isfinite(cv), cv, jnp.inf)
        qd_k = vs[jnp.argmin(cv)]
        if static.record:
            ee_s = jax.vmap(lambda qq: kinematics.forward(arm, Tb, qq)[:3, 3])(qs)
            return (q_k, qd_k), (q_k, qd_k, ee_s, cq, T_aim[:3, 3])
        return (q_k, qd_k), (q_k, qd_k)

    ks = jnp.arange(1, static.n_int, dtype=p.q0.dtype)
    keys = jax.random.split(key, static.n_int - 1)
    qd0 = jnp.zeros_like(p.q0)
    (q_n, qd_n), hist = jax.lax.scan(step, (p.q0, qd0), (ks, idx[1:-1], keys))
    q_hist, qd_hist = hist[0], hist[1]

    # 5. Last segment: IK at t_f, joint rates from the pseudo-inverse.
    Tb_f, xb_f = base_at(i_f)
    gr_f = grasp_at(i_f)
    q_f, ik_ok, ik_it, ik_res = ik_dls(
        arm, Tb_f, gr_f.T, q_n, p.ik_damping, static.ik_iters, 0.1 * p.tol_position, 0.1 * p.tol_attitude
    )
    J_f = kinematics.jacobian(arm, Tb_f, q_f)
    twist_gr_f = jnp.concatenate([gr_f.v, gr_f.omega])
    qd_f = jnp.linalg.pinv(J_f[:, 6:]) @ (twist_gr_f - J_f[:, :6] @ xb_f)

    q_way = jnp.concatenate([p.q0[None], q_hist, q_f[None]])
    qd_way = jnp.concatenate([qd0[None], qd_hist, qd_f[None]])

    # 6. Checks over the whole joint trajectory.
    vpk, apk = jax.vmap(_hermite_peaks, in_axes=(0, 0, 0, 0, None))(
        q_way[:-1], qd_way[:-1], q_way[1:], qd_way[1:], dt_int
    )
    peak_qd_frac = jnp.max(vpk / arm.qd_max[None])
    peak_qdd_frac = jnp.max(apk / arm.qdd_max[None])
    q_fine, _ = sample_segments(q_way, qd_way, dt_int, static.substeps)  # (N_int*substeps+1, N)
    i_fine = i_start + jnp.round(jnp.linspace(0.0, 1.0, q_fine.shape[0]) * (i_f - i_start)).astype(jnp.int32)
    joint_limit = jnp.any(q_fine < arm.q_min[None] - 1e-9) | jnp.any(q_fine > arm.q_max[None] + 1e-9)

    def check_point(q, i):
        Tb, _ = base_at(i)
        c_t, c_b = _clearances_of_q_soa(p, Tb, q[:, None])
        c_t, c_b = c_t[0], c_b[0]
        return kinematics.manipulability(arm, q), c_t, c_b

    w_fine, ct_fine, cb_fine = jax.vmap(check_point)(q_fine, i_fine)
    # The end-effector touches the grasp fixture at t_f by design; the
    # clearance to the target body is that of the links (fixture stands proud).
    min_clear = jnp.minimum(jnp.min(ct_fine), jnp.min(cb_fine))
    min_w = jnp.min(w_fine)

    # FoV over the whole timeline up to t_f.
    # fov_margin reads the boresight column only; XLA drops the rest of the frame.
    fov_all = jax.vmap(lambda r: los.fov_margin(los.los_frame(r), r, p.target_radius, p.fov))(xs[:, :3])
    fov_margin = jnp.min(jnp.where(jnp.arange(n_total + 1) <= i_f, fov_all, jnp.inf))

    # Capture check, eqs. (1)-(4), re-evaluated from FK at t_f.
    T_ee_f = kinematics.forward(arm, Tb_f, q_f)
    twist_f = J_f @ jnp.concatenate([xb_f, qd_f])
    pos_err = safe_norm(T_ee_f[:3, 3] - gr_f.T[:3, 3])
    att_err = orientation_error(T_ee_f[:3, :3], gr_f.T[:3, :3])
    vel_err = safe_norm(twist_f[:3] - gr_f.v)
    rate_err = safe_norm(twist_f[3:] - gr_f.omega)
    miss = (
        (pos_err > p.tol_position)
        | (att_err > p.tol_attitude)
        | (vel_err > p.tol_velocity)
        | (rate_err > p.tol_rate)
    )

    t_way = idx.astype(q_way.dtype) * dt
    ee_way = jax.vmap(lambda q, i: kinematics.forward(arm, base_at(i)[0], q)[:3, 3])(q_way, idx)
    grasp_way = jax.vmap(lambda i: grasp_at(i).T[:3, 3])(idx)
    base_way = xs[jnp.clip(idx, 0, n_total), :3]
    base_vel_way = xs[jnp.clip(idx, 0, n_total), 3:]

    metrics = dict(
        delta_v=gres.delta_v,
        t_arrival=gres.t_arrival,
        t_capture=i_f.astype(q_way.dtype) * dt,
        pos_error=pos_err,
        att_error_deg=jnp.rad2deg(att_err),
        vel_error=vel_err,
        rate_error_deg_s=jnp.rad2deg(rate_err),
        min_manipulability=min_w,
        peak_qd_frac=peak_qd_frac,
        peak_qdd_frac=peak_qdd_frac,
        min_keep_out_h=gres.min_keep_out_h,
        min_clearance=min_clear,
        fov_margin_deg=jnp.rad2deg(fov_margin),
        ik_iters=ik_it,
        ik_residual=ik_res,
        saturation_frac=gres.saturation_frac,
    )
    traj = dict(
        t_way=t_way,
        q_way=q_way,
        qd_way=qd_way,
        ee_way=ee_way,
        grasp_way=grasp_way,
        base_way=base_way,
        base_vel_way=base_vel_way,
        station=station,
    )
    finite = jnp.all(jnp.array([jnp.all(jnp.isfinite(v)) for v in traj.values()]))
    finite = finite & jnp.all(jnp.isfinite(jnp.array([metrics[k] for k in metrics if k != "t_arrival"])))
    timeout = (~gres.arrived) | (gres.t_arrival > p.t_max)

    bits = {
        "BASE_TIMEOUT": timeout,
        "KEEP_OUT": gres.min_keep_out_h < 0,
        "ARM_COLLISION": min_clear < 0,
        "IK_FAILED": ~ik_ok,
        "CAPTURE_MISS": miss,
        "JOINT_LIMIT": joint_limit,
        "NONFINITE": ~finite,
        "JOINT_RATE": peak_qd_frac > 1.0 + 1e-9,
        "JOINT_ACCEL": peak_qdd_frac > 1.0 + 1e-9,
        "NEAR_SINGULAR": min_w < p.w_min,
        "FOV_LOST": fov_margin < 0,
    }
    failures = jnp.zeros((), jnp.int32)
    for name, flag in bits.items():
        failures = failures | jnp.where(flag, FAILURE_MODES[name][0], 0).astype(jnp.int32)
    success = (failures & SERIOUS) == 0
    out = Outcome(success=success, failures=failures, **metrics, **traj)
    if static.record:
        return out, gres, Trace(t=t_way[1:-1], ee_samples=hist[2], config_cost=hist[3], aim=hist[4])
    return out, gres


def plan_trace(p: PlanParams, key, static: PlanStatic):
    """``plan_with_guidance`` that also returns the ``Trace`` of the sample
    clouds (for notebooks and figures; same waypoints as ``plan``)."""
    return plan_with_guidance(p, key, static._replace(record=True))


_plan_batch = jax.jit(jax.vmap(plan, in_axes=(0, 0, None)), static_argnums=2)


def plan_batch(p: PlanParams, keys, static: PlanStatic) -> Outcome:
    """``vmap(plan)`` over a leading scenario axis (params and keys); one
    compiled program per ``static``."""
    return _plan_batch(strong_dtypes(p), keys, static)
