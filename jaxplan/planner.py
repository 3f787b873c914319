"""NOISBPP joint planner, the capture state, and the outcome of one capture
scenario (seed §3.2 Algorithm 1; SPEC §2.4–2.5).

One scenario, end to end, is the pure function ``plan(params, key, static)``,
written as its phases:

1. ``timeline``: the target's tumble (``attitude.propagate``) on the
   guidance grid, the station facing the grasp's path (below), adaptive
   LQR/APF guidance to it (``guidance.simulate``) and station keeping; the
   LOS attitude gives the base pose at every step;
2. ``capture_state``: the capture instant t_f, the joint angles there (IK to
   the grasp frame with the base pose at t_f) and the joint rates that
   match the grasp frame's twist, decided *first*, among several window
   instants and IK starts, so that the rest of the plan can be built to
   reach them within the limits;
3. ``noisbpp_step`` on ``t_2 … t_{N_int}``: at each step, N_S
   configurations drawn in the reachable box (eqs. 6, 8), scored, the best
   kept; then N_S velocities (eq. 7), scored with the segment that reaches
   them; every sample must be able to reach the capture state in the time
   left (``profiles.rate_interval``);
4. the last segment, from the last waypoint to the capture state (a
   segment like the others, feasible by construction);
5. ``check_trajectory``: every failure mode of SPEC §2.5 on the whole
   continuous trajectory (``joint_state`` evaluates it).

Joint trajectory (``profiles``). Between waypoints each joint follows the
minimum-acceleration double-integrator profile that joins the two states in
Δt_int with |θ̇| ≤ margin·θ̇_MAX; its peaks are exact, so eqs. (7)–(8) are
checked on the continuous trajectory, not at samples. The planner builds
every segment for ``limit_margin``·θ̇_MAX and ``limit_margin``·θ̈_MAX
(default 0.99: headroom for rounding); the checks use the limits
themselves.

Feasible by construction. A sample (θ_k, θ̇_k) at t_k is kept only if the
segment from the previous waypoint reaches it within the limits *and* the
capture state (θ_f, θ̇_f) can still be reached from it in t_f − t_k
(per joint, the fixed-time double-integrator test in closed form). Row 0
of every cloud is the state at t_k of the minimum-acceleration profile from
the previous waypoint straight to the capture state, which passes both
tests whenever the previous waypoint did; so once the capture state is
reachable from the arm at rest at t_start, every waypoint is, and the whole
trajectory including the last segment respects eqs. (7)–(8). Where no
candidate capture state is reachable (a joint limit far too low, an
unreachable grasp) the planner still returns its best trajectory, and the
checks flag it.

Capture state (``capture_state``). Candidates are the instant of least
grasp-to-shoulder distance in each of ``N_TF`` parts of the window, each
with the IK started from q0 (re-solved later from the approach by
``refine_capture``), solved in parallel (``vmap``). The joint rates at t_f are
``θ̇ = J_m⁺(Ẋ_gr − J_Cb Ẋ_Cb)`` plus the null-space motion that minimises
the largest |θ̇_i|/θ̇_MAX,i (exact, over the breakpoints of that piecewise
linear function); near a singularity J_m⁺ gives large rates and the
candidate loses. A candidate is feasible when its IK converged, its rates
are within the limits, it is reachable from the arm at rest at t_start and
its links clear the target and the base; among feasible ones the least
``max |θ̇_i|/θ̇_MAX,i + w_min / w(θ_f)`` wins (rate headroom, then
manipulability).

Time grid. Everything lives on the guidance step ``dt``: ``Δt_int`` and the
window are whole multiples of it (checked when the scenario is built), so the
base and target states at the planner's instants are exact samples, not
interpolations.

Station (``PlanParams.face_grasp``, scenario key ``guidance.station_mode``):
the target's tumble does not depend on the chaser, so it is propagated
first; in ``"facing"`` mode (default) the base holds ``‖guidance.station‖``
from the target along the direction the grasp point faces most often
(``select_station``), so that the grasp comes round in front of the arm;
``"fixed"`` holds at ``guidance.station`` as given. The direction is
counted over the expected capture window, from a first pass of the
guidance to the configured station (``timeline``).

Sampling (``static.sampling``):

- ``"uniform"``: the seed's plain algorithm, every sample uniform in the box
  (with the reachability test, which the success definition needs);
- ``"guided"`` (default): the seed's "optimal-guided" exploration made
  explicit:

  * half the configuration samples are Gaussian around the weighted
    damped-least-squares step that reduces the pose error at t_k (joint
    motion weighted ``1/(1 − ρ²)`` toward a limit, ``_limit_weights``), and
    half the velocity samples around the velocity that tracks the grasp
    frame;
  * the pose cost aims at a pre-grasp point ``standoff·(1 − k/N_int)``
    metres out along the grasp frame's approach axis, the grasp frame being
    the one at t_k once at most ``LEAD_ANGLE`` of tumble is left before t_f,
    and the one at that instant before (``_aim_row``);
  * configurations are kept ``θ̇_MAX·Δt_int/4`` inside the joint limits;
  * the clearance is scored at the waypoint, at the segment's midpoint and
    where the arm would stop braking at θ̈_MAX from the rate it arrives with
    (the planner is greedy: a waypoint that is clear but heading into the
    body at speed is not safe);
  * a segment that leaves the joint limits (exact extremum of its profile,
    ``profiles.segment_range``) is penalised by ``LIMIT_PENALTY`` per rad,
    and its midpoint clearance is scored.

The IK uses the same joint weighting and freezes a joint that sits at a
limit and is pushed outward (joint clamping).

Cost weights grow toward t_f as ``(k/N_int)^growth`` for the pose and
end-effector-velocity terms (the seed's trade-off between exploration early
and convergence late).
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp

from . import attitude, guidance, kinematics, los, profiles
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
    "timeline",
    "capture_state",
    "noisbpp_step",
    "branch_limits",
    "check_trajectory",
    "joint_state",
    "trajectory_segments",
    "Timeline",
    "CaptureState",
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
    "JOINT_RATE": (1 << 7, True),
    "JOINT_ACCEL": (1 << 8, True),
    "NEAR_SINGULAR": (1 << 9, False),
    "FOV_LOST": (1 << 10, True),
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
    acceleration: jax.Array  # acceleration of the segment's profile / θ̈_MAX, squared
    growth: jax.Array  # exponent of the growth toward t_f


class PlanParams(NamedTuple):
    """Traced inputs of one scenario (a pytree; batch over leading axes)."""

    guidance: guidance.GuidanceParams
    arm: kinematics.Arm
    q0: jax.Array  # (N,) initial joint angles, rad
    branch_margin: jax.Array  # (N,) IK branch margins, rad (``branch_limits``)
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
    limit_margin: jax.Array  # () the plan is built for this fraction of θ̇_MAX and θ̈_MAX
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
    # Trajectory: the waypoints, and the rate cap of the profiles between
    # them; ``joint_state`` evaluates the exact continuous trajectory.
    t_way: jax.Array  # (N_int+1,) s
    q_way: jax.Array  # (N_int+1, N) rad
    qd_way: jax.Array  # (N_int+1, N) rad/s
    qd_cap: jax.Array  # (N,) rate cap of the segment profiles (limit_margin·θ̇_MAX), rad/s
    ee_way: jax.Array  # (N_int+1, 3) end-effector position, LVLH, m
    grasp_way: jax.Array  # (N_int+1, 3) grasp point, LVLH, m
    base_way: jax.Array  # (N_int+1, 3) base position, LVLH, m
    base_vel_way: jax.Array  # (N_int+1, 3) base velocity, LVLH, m/s
    station: jax.Array  # (3,) the station the base held, LVLH, m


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
    return Jw.T @ _spd_solve(JJt, e)


def _spd_solve(M, b):
    """``M⁻¹ b`` for a small symmetric positive-definite M (n, n), by an
    unrolled LDLᵀ factorisation.

    Elementwise code that XLA fuses into a few loops over the batch,
    where ``jnp.linalg.solve`` costs an LU and two triangular solves as
    separate LAPACK calls per matrix: the IK's iterations, three solves
    each, were 70% LAPACK calls (issue 12). M here is J W⁻¹Jᵀ + λ²I with
    λ > 0, so its pivots are ≥ λ²."""
    n = M.shape[0]
    zero = jnp.zeros((), M.dtype)
    L = [[None] * n for _ in range(n)]
    d = [None] * n
    for k in range(n):
        d[k] = M[k, k] - sum((L[k][j] * L[k][j] * d[j] for j in range(k)), zero)
        for i in range(k + 1, n):
            L[i][k] = (M[i, k] - sum((L[i][j] * L[k][j] * d[j] for j in range(k)), zero)) / d[k]
    y = [None] * n
    for i in range(n):
        y[i] = b[i] - sum((L[i][j] * y[j] for j in range(i)), zero)
    x = [None] * n
    for i in reversed(range(n)):
        x[i] = y[i] / d[i] - sum((L[j][i] * x[j] for j in range(i + 1, n)), zero)
    return jnp.stack(x)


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
        T, Jm = kinematics.pose_and_arm_jacobian(arm, T_base, q)  # one FK for both
        e = _pose_error(T, T_d)
        ok = (safe_norm(e[:3]) < tol_pos) & (orientation_error(T[:3, :3], T_d[:3, :3]) < tol_att)
        first = jnp.where(ok & (first < 0), i, first)
        w = _limit_weights(q, arm.q_min, arm.q_max)
        dq = _dls(Jm, e, lam, w)
        # Joint clamping: a joint at a limit that the step pushes outward is
        # frozen (its column removed) and the step recomputed, so that the
        # redundant joints take over instead of the solver stalling there.
        blocked = ((q >= arm.q_max - 1e-9) & (dq > 0)) | ((q <= arm.q_min + 1e-9) & (dq < 0))
        Jc = jnp.where(blocked[None], 0.0, Jm)
        dq = jnp.where(blocked, 0.0, _dls(Jc, e, lam, w))
        # Secondary task: the self-motion toward the start, so that the
        # solution is the one nearest q_init rather than wherever the
        # null space drifts (a redundant arm has a continuum of solutions).
        # Faded out as the pose error vanishes: the damped projection is not
        # exactly in the null space, and would hold the solution off it.
        fade = jnp.minimum(1.0, safe_norm(e) / 0.1)
        d0 = jnp.where(blocked, 0.0, IK_NULL_GAIN * fade * (q_init - q))
        dq = dq + d0 - _dls(Jc, Jc @ d0, lam)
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


@jax.jit
def _clearance_and_w_soa(p: PlanParams, T_base, q):
    """(min clearance, manipulability) of S configurations q (N, S)."""
    o, z, _, p_ee = kinematics.frames_soa(p.arm, T_base, q)
    c_t, c_b = _clearances_soa(p, T_base, o + [p_ee])
    return jnp.minimum(c_t, c_b), kinematics.manipulability_soa(o, z, p_ee)


def _uniform(bits, dtype):
    """U[0, 1) from 32-bit random words, one each, at float32 resolution
    (2^-23: the sample clouds need no finer grid than 1e-7 of their box)."""
    f = jax.lax.bitcast_convert_type((bits >> 9) | jnp.uint32(0x3F800000), jnp.float32) - 1.0
    return f.astype(dtype)


def _centred(bits, dtype):
    """Zero-mean, unit-variance draws from 32-bit words, one each: the sum
    of two U[0, 1) made from the word's halves (16 bits each), minus 1,
    times √6 (a triangular density on ±√6). The guided clouds are clipped
    to their boxes anyway; a normal's erfinv cost 17 ns a draw, a third of
    a NOISBPP step (issue 12)."""
    lo = (bits & jnp.uint32(0xFFFF)).astype(jnp.float32)
    hi = (bits >> 16).astype(jnp.float32)
    return ((lo + hi + 1.0) * (1.0 / 65536.0) - 1.0).astype(dtype) * jnp.sqrt(6.0).astype(dtype)


def step_draws(key, n_s: int, n_guided: int, N: int, dtype):
    """One NOISBPP step's random numbers, (2, N_S, N): [0] for the
    configuration cloud, [1] for the velocities; in each, rows
    ``:n_guided`` are ``_centred`` (the guided clouds) and the rest
    ``_uniform``. One 32-bit word each.

    Materialised through a product with the identity (see
    ``_materialise``): left to itself, XLA's CPU backend fuses threefry
    into the loops that build the clouds, 20× slower than the same words
    drawn on their own (issue 12)."""
    bits = jax.random.bits(key, (2, n_s, N), jnp.uint32)
    rows = jnp.arange(n_s)[None, :, None]
    x = jnp.where(rows < n_guided, _centred(bits, dtype), _uniform(bits, dtype))
    x = jnp.matmul(jnp.eye(2, dtype=dtype), x.reshape(2, -1), precision=jax.lax.Precision.HIGHEST)
    return x.reshape(2, n_s, N)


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


def _materialise(*xs):
    """``xs`` (vectors of one shape), computed once into a buffer before the
    sample clouds use them.

    XLA's CPU backend fuses a per-step vector into every loop over the
    samples that reads it and recomputes it for each sample: the ~200
    selects, square roots and divisions behind a rate interval, 256 times
    (a third of a NOISBPP step, issue 12). ``optimization_barrier`` does not
    stop it (the CPU pipeline drops barriers before fusion); a product with
    the identity does, as a dot's operands are materialised. Exact for
    finite values (the callers' are)."""
    x = jnp.stack(xs)
    x = jnp.matmul(jnp.eye(len(xs), dtype=x.dtype), x, precision=jax.lax.Precision.HIGHEST)
    return tuple(x[i] for i in range(len(xs)))


def _argmin(c):
    """``argmin`` of a cloud's costs (S,), the first index on ties.

    The least cost by a plain min, then the least index that attains it
    by an integer min: two vectorised reductions. ``jnp.argmin``'s
    variadic reduction is not vectorised by XLA's CPU backend, which also
    fused the whole cost computation into it: the two argmins of a NOISBPP
    step took 17 ms per 100 scenarios, 40% of the step (issue 12)."""
    m = jnp.min(c)
    idx = jnp.arange(c.shape[0], dtype=jnp.int32)
    return jnp.min(jnp.where(c == m, idx, c.shape[0] - 1))


def _rows(op, x):
    """Reduce (N, S) over its N rows by the elementwise ``op``, unrolled.

    XLA's CPU reduction over a leading axis of 7 (the middle axis under the
    scenario vmap) is neither vectorised nor fused with its producer well:
    ``jnp.all(lo <= hi, axis=0)`` of the rate intervals took 7.9 ms per
    step of 100 scenarios against 2.3 ms unrolled (issue 12)."""
    out = x[0]
    for j in range(1, x.shape[0]):
        out = op(out, x[j])
    return out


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
    jl = _rows(jnp.add, ((q - col(mid)) / col(half_range)) ** 8)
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
        more, w_more = jax.lax.map(lambda qq: _clearance_and_w_soa(p, Tb, qq), q_more)
        # A waypoint or segment midpoint in contact is not a candidate.
        hit = jnp.minimum(clear, more[0]) < 0
        clear = jnp.minimum(clear, jnp.minimum(more[0], more[1]))
        # The segment's midpoint too: the waypoints can lie either side of a
        # singularity (the elbow straight, q crossing it between them).
        wq = jnp.minimum(wq, w_more[0])
    else:
        hit = clear < 0
    clear = jnp.exp(-clear / 0.1)
    cost = (
        wgrow * (W.position * e_pos + W.orientation * e_att)
        + W.joint_limit * jl
        + W.manipulability * sing
        + W.clearance * clear
    )
    # Near a singularity (w < SING_GUARD·w_min) a sample is all but ruled
    # out: the plain w_min/w term is outweighed by the pose error while the
    # grasp is still out of reach, and the arm would stretch through the
    # elbow singularity toward it.
    cost = cost + jnp.where(wq < SING_GUARD * p.w_min, SING_PENALTY, 0.0)
    return jnp.where(hit, jnp.inf, cost)


def velocity_cost(
    p: PlanParams, dt_int, guided: bool, qd, q_prev, qd_prev, q_k, Jm, Jb, xb, twist_gr, wgrow, Tb
):
    """Cost of S velocity samples ``qd`` (N, S) at the waypoint ``q_k``:
    end-effector twist error, joint-rate proximity, the acceleration of the
    segment's minimum-acceleration profile (``profiles.segment``) against
    θ̈_MAX (guided: its excursion past the joint limits and the clearance at
    its midpoint)."""
    arm, W, col = p.arm, p.weights, _col
    lo_lim, hi_lim = arm.q_min, arm.q_max
    N = qd.shape[0]
    # qd: (N, S). J_m q̇ as N broadcast multiply-adds per row.
    base_tw = Jb @ xb - twist_gr
    e_v = _norm_l([base_tw[r] + sum(Jm[r, k] * qd[k] for k in range(N)) for r in range(6)])
    vl = _rows(jnp.add, (qd / col(arm.qd_max)) ** 8)
    q0, v0, q1 = col(q_prev), col(qd_prev), col(q_k)
    seg = profiles.segment(q0, v0, q1, qd, dt_int, col(_profile_cap(p)))
    acc = _rows(jnp.maximum, seg.a / col(arm.qdd_max))
    cost = wgrow * W.velocity * e_v + W.velocity_limit * vl + W.acceleration * acc**2
    if guided:
        # The segment itself must stay inside the joint limits (the profile
        # can overshoot the waypoints): a steep penalty on the excess.
        s_lo, s_hi = profiles.segment_range(seg, q0, v0, q1, qd, dt_int)
        excess = jnp.maximum(col(lo_lim) - s_lo, 0.0) + jnp.maximum(s_hi - col(hi_lim), 0.0)
        cost = cost + LIMIT_PENALTY * _rows(jnp.add, excess)
        # Clearance at the segment's true midpoint, which v1 shapes.
        q_mid = profiles.evaluate(seg, q0, v0, q1, qd, dt_int, 0.5 * dt_int)[0]
        c_t, c_b = _clearances_of_q_soa(p, Tb, q_mid)
        cost = cost + W.clearance * jnp.exp(-jnp.minimum(c_t, c_b) / 0.1)
    return cost


def _base_pose(x):
    """Base transform (4×4) and twist [ṙ; ω] (LVLH) from a CW state row."""
    R, w = los.los_attitude(x[:3], x[3:])
    T = jnp.eye(4, dtype=x.dtype).at[:3, :3].set(R).at[:3, 3].set(x[:3])
    return T, jnp.concatenate([x[3:], w])


LIMIT_PENALTY = 1e3  # guided mode: cost per rad of a segment beyond a joint limit
N_TF = 8  # capture-instant candidates: the best instant of each eighth of the window
IK_NULL_GAIN = 0.1  # IK: fraction of the way back to q_init per iteration, in the null space
SING_GUARD = 6.0  # a configuration sample with w < SING_GUARD·w_min is penalised by SING_PENALTY
SING_PENALTY = 1e3
N_BLOCKS = 4  # NOISBPP steps in this many blocks; the capture state is refined before blocks 2..
LEAD_ANGLE = 0.5  # rad of tumble before t_f over which the approach tracks the grasp frame
STATION_STRIDE = 10  # guidance steps between candidate station directions
STATION_CONE_DEG = 20.0  # a grasp direction within this angle counts as "facing"
STATION_CHUNK = 16  # horizon steps per iteration of the station count's scan


def select_station(r_grasp, station, i_lo=None, i_hi=None):
    """Station facing the grasp point's path: ``‖station‖`` along the grasp
    direction that the grasp point visits most often over rows
    ``i_lo .. i_hi`` of the horizon (default: all of it).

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
      i_lo, i_hi: () int, the rows counted (the expected capture window);
        candidates outside them are never chosen.
    """
    rows = jnp.arange(r_grasp.shape[0])
    inside = jnp.ones(r_grasp.shape[0], bool)
    if i_lo is not None:
        inside = (rows >= i_lo) & (rows <= i_hi)
    u = r_grasp / jnp.maximum(safe_norm(r_grasp)[:, None], 1e-12)
    cand = u[::STATION_STRIDE]
    cand_in = inside[::STATION_STRIDE]
    u = jnp.where(inside[:, None], u, 0.0)  # a zero row is never within the cone
    cos_cone = jnp.cos(jnp.deg2rad(STATION_CONE_DEG))
    # A scan over the horizon in chunks of STATION_CHUNK steps, each step's
    # comparison with every candidate added to the counts as it is made
    # (unrolled in the chunk): nothing of size candidates × steps is ever
    # materialised. A tensor of the comparisons, reduced over the steps,
    # took 8× longer on a CPU: XLA writes it out (100 MB per 100
    # scenarios) and tree-reduces it (issue 12). A zero row pads the
    # horizon; it is never within the cone.
    C = STATION_CHUNK
    n = -(-u.shape[0] // C)
    u_c = jnp.pad(u, ((0, n * C - u.shape[0]), (0, 0))).reshape(n, C, 3)
    cT = cand.T

    def count(acc, b):
        for i in range(C):
            cos_uc = cT[0] * b[i, 0] + cT[1] * b[i, 1] + cT[2] * b[i, 2]
            acc = acc + (cos_uc > cos_cone).astype(jnp.int32)
        return acc, None

    score, _ = jax.lax.scan(count, jnp.zeros(cand.shape[0], jnp.int32), u_c)  # steps within the cone
    score = jnp.where(cand_in, score, -1)
    return safe_norm(station) * cand[jnp.argmax(score)]


class Timeline(NamedTuple):
    """Phase 1: everything that does not depend on the arm."""

    tq: jax.Array  # (n+1, 4) target attitude on the guidance grid
    tw: jax.Array  # (n+1, 3) target body rate, rad/s
    station: jax.Array  # (3,) the station the base holds, LVLH, m
    gres: guidance.GuidanceResult
    i_arrival: jax.Array  # () int, guidance row of the arrival (clipped to the horizon)
    m: jax.Array  # () int, guidance steps per Δt_int
    dt_int: jax.Array  # () s


class CaptureState(NamedTuple):
    """Phase 2: the state the arm must be in at t_f."""

    i_f: jax.Array  # () int, guidance row of t_f
    q: jax.Array  # (N,) joint angles at t_f (IK), rad
    qd: jax.Array  # (N,) joint rates at t_f, rad/s
    ik_ok: jax.Array  # () bool, IK converged
    ik_iters: jax.Array  # () int
    ik_residual: jax.Array  # () m + rad
    feasible: jax.Array  # () bool: rates within the limits, reachable from rest, links clear


def _window_start(p: PlanParams, static: PlanStatic, i_arrival, m):
    """Guidance row of the capture window's first instant: the earliest
    instant, N_int·Δt_int (m rows each) after the arrival, plus window[0]."""
    return i_arrival + static.n_int * m + jnp.round(p.window[0] / p.guidance.dt).astype(jnp.int32)


def timeline(p: PlanParams, static: PlanStatic) -> Timeline:
    """Target tumble, station and base guidance over the whole horizon."""
    g = p.guidance
    n_total = static.grid.n_steps
    tq, tw = attitude.propagate(p.inertia, p.tq0, p.omega0, g.dt, n_total)
    # Only the grasp point's position is needed at every step (station
    # choice); the full grasp state and base pose are built at the few steps
    # the planner reads (issue 6).
    r_grasp_all = jax.vmap(lambda q: jnp.sum(attitude.dcm(q) * p.grasp_p[:, None], axis=0))(tq)
    m = jnp.maximum(jnp.round(p.dt_int / g.dt).astype(jnp.int32), 1)
    m = jnp.minimum(m, static.max_steps_int)
    # Facing mode: the station is chosen for the capture window, which
    # starts N_int·Δt_int after the arrival; a first pass of the guidance
    # (to the configured station) gives the arrival. Over the whole horizon
    # instead, the choice is dominated by the approach, and where the
    # fixture's motion changes (a tumble near the intermediate axis) it
    # faced elsewhere during the window: 15 of 200 scenarios with the
    # fixture on the intermediate face (+y) never reachable (issue 12).
    i_arr0 = jnp.minimum(guidance.simulate(g, static.grid).i_arrival, n_total)
    i_lo = _window_start(p, static, i_arr0, m)
    i_hi = i_lo + jnp.round((p.window[1] - p.window[0]) / g.dt).astype(jnp.int32)
    station = jnp.where(p.face_grasp, select_station(r_grasp_all, g.station, i_lo, i_hi), g.station)
    gres = guidance.simulate(g._replace(station=station), static.grid)
    return Timeline(
        tq=tq,
        tw=tw,
        station=station,
        gres=gres,
        i_arrival=jnp.minimum(gres.i_arrival, n_total),
        m=m,
        dt_int=m * g.dt,
    )


def _grasp_at(p: PlanParams, tl: Timeline, i):
    i = jnp.clip(i, 0, tl.tq.shape[0] - 1)
    return grasp_state(tl.tq[i], tl.tw[i], p.grasp_p, p.grasp_R)


def _base_at(tl: Timeline, i):
    return _base_pose(tl.gres.x[jnp.clip(i, 0, tl.gres.x.shape[0] - 1)])


CAP_SLACK = 1e-6  # the profiles' rate cap is this much (relative) above the tests' rate limit


def _plan_limits(p: PlanParams):
    """(rate, acceleration) limits the plan's reachability tests use, (N,) each.

    The segment profiles are built with a rate cap ``CAP_SLACK`` above the
    tests' rate (``_profile_cap``): a waypoint pair that the tests accept
    exactly on their boundary (a joint cruising at the rate limit through a
    whole segment) then has a well-conditioned profile, instead of one
    whose acceleration is a ratio of two rounding errors."""
    return p.limit_margin * p.arm.qd_max, p.limit_margin * p.arm.qdd_max


def _profile_cap(p: PlanParams):
    return (1.0 + CAP_SLACK) * p.limit_margin * p.arm.qd_max


def capture_rates(Jm, twist, v_cap):
    """Joint rates with ``J_m θ̇ = twist`` that minimise max_i |θ̇_i| / v_cap_i.

    The minimum-norm solution by SVD, plus the multiple λ of the first
    null-space direction (N > 6) at which the largest scaled rate is least:
    that function of λ is convex and piecewise linear, so its minimum lies
    where two scaled rates meet with opposite slopes, and every such
    breakpoint is tried. Singular values are floored at 1e-9, so a
    singular J_m gives large, finite rates."""
    N = Jm.shape[1]
    U, S, Vt = jnp.linalg.svd(Jm, full_matrices=True)
    r = min(6, N)
    v = Vt[:r].T @ ((U.T @ twist)[:r] / jnp.maximum(S[:r], 1e-9))
    if N <= 6:
        return v
    a, b = v / v_cap, Vt[6] / v_cap
    ai, aj, bi, bj = a[:, None], a[None, :], b[:, None], b[None, :]

    def cross(num, den):
        ok = jnp.abs(den) > 1e-12
        return jnp.where(ok, num / jnp.where(ok, den, 1.0), 0.0).reshape(-1)

    lam = jnp.concatenate([jnp.zeros(1, v.dtype), cross(aj - ai, bi - bj), cross(-aj - ai, bi + bj)])
    f = jnp.max(jnp.abs(a[None, :] + lam[:, None] * b[None, :]), axis=1)
    # Where the minimum is flat (the largest rate has no null-space
    # component), the least |λ| among the minimisers: a tie broken by
    # rounding would make a batched and a single plan differ.
    flat = f <= jnp.min(f) * (1.0 + 1e-9) + 1e-15
    return v + lam[jnp.argmin(jnp.where(flat, jnp.abs(lam), jnp.inf))] * Vt[6]


def _aim(p: PlanParams, static: PlanStatic, gr, k):
    """The pose the approach aims at, at waypoint k: the grasp frame, moved
    ``standoff·(1 − k/N_int)`` out along its approach axis (guided mode)."""
    if static.sampling != "guided":
        return gr.T
    off = p.standoff * (1.0 - k / static.n_int)
    return gr.T.at[:3, 3].add(-off * gr.T[:3, 2])


def _aim_row(p: PlanParams, static: PlanStatic, tl: Timeline, cap, i_k):
    """Guidance row of the grasp frame the approach aims at from t_k: t_k
    itself once the target has at most ``LEAD_ANGLE`` of tumble left before
    t_f (|ω|·(t_f − t_k)), and before that the instant LEAD_ANGLE before
    t_f, which the arm waits at (zero twist). Tracking a fast-tumbling
    fixture over the whole approach drags the arm round the far side of
    the body."""
    if static.sampling != "guided":
        return i_k
    w = safe_norm(tl.tw[jnp.clip(i_k, 0, tl.tw.shape[0] - 1)])
    n_lead = LEAD_ANGLE / (jnp.maximum(w, 1e-9) * p.guidance.dt)
    n_lead = jnp.minimum(n_lead, 1e6).astype(jnp.int32)
    return jnp.maximum(i_k, cap.i_f - n_lead)


def _capture_arm(p: PlanParams):
    """The arm with its limits narrowed, for the capture configuration's IK,
    by the braking distance θ̇_MAX² / (2 θ̈_MAX) (at most a quarter of the
    range): a capture configuration on a limit, with the joint moving away
    from it at t_f, could only be arrived at from beyond it (JOINT_LIMIT on
    10 of 1,000 Envisat-class scenarios, the wrist on its limit, issue 12)."""
    a = p.arm
    v_cap, a_cap = _plan_limits(p)
    d = jnp.minimum(v_cap * v_cap / (2.0 * a_cap), 0.25 * (a.q_max - a.q_min))
    return a._replace(q_min=a.q_min + d, q_max=a.q_max - d)


def capture_state(p: PlanParams, static: PlanStatic, tl: Timeline) -> CaptureState:
    """t_f, θ_f and θ̇_f: the best of the window-instant × IK-start candidates
    (see the module docstring)."""
    arm, dt = p.arm, p.guidance.dt
    v_cap, a_cap = _plan_limits(p)
    i_lo = _window_start(p, static, tl.i_arrival, tl.m)
    n_win = jnp.clip(jnp.round((p.window[1] - p.window[0]) / dt).astype(jnp.int32) + 1, 1, static.n_window)
    cand = i_lo + jnp.arange(static.n_window, dtype=jnp.int32)

    def shoulder_dist(i):
        Tb, _ = _base_at(tl, i)
        T0 = Tb @ arm.T_mount
        sh = T0[:3, 3] + arm.d[0] * T0[:3, 2]  # joint-2 centre on the joint-1 axis
        return safe_norm(_grasp_at(p, tl, i).T[:3, 3] - sh)

    dist = jax.vmap(shoulder_dist)(cand)
    dist = jnp.where(jnp.arange(static.n_window) < n_win, dist, jnp.inf)
    # The best instant of each part of the window (a part past n_win falls
    # back on the best instant overall).
    K = min(N_TF, static.n_window)
    L = -(-static.n_window // K)
    parts = jnp.pad(dist, (0, K * L - static.n_window), constant_values=jnp.inf).reshape(K, L)
    i_c = i_lo + jnp.arange(K, dtype=jnp.int32) * L + jnp.argmin(parts, axis=1).astype(jnp.int32)
    i_c = jnp.where(jnp.isfinite(jnp.min(parts, axis=1)), i_c, cand[jnp.argmin(dist)])
    i_c = jnp.where(p.fixed_tf, i_lo, i_c)
    # Every candidate's IK starts from the arm's initial configuration: IK
    # starts moved along the self-motion led to capture states that the
    # approach does not arrive in; ``refine_capture`` re-solves from it.
    i_all = i_c
    q_init = jnp.broadcast_to(p.q0, (K,) + p.q0.shape)
    T_total = static.n_int * tl.dt_int

    def candidate(i, q_init):
        Tb, xb = _base_at(tl, i)
        gr = _grasp_at(p, tl, i)
        # A first capture configuration, from the arm's start; it is
        # re-solved from where the approach arrives (``refine_capture``).
        tol = (0.1 * p.tol_position, 0.1 * p.tol_attitude)
        q_f, ok, it, res = ik_dls(arm_ik, Tb, gr.T, q_init, p.ik_damping, static.ik_iters, *tol)
        J = kinematics.jacobian(arm, Tb, q_f)
        qd_f = capture_rates(J[:, 6:], jnp.concatenate([gr.v, gr.omega]) - J[:, :6] @ xb, v_cap)
        rho = jnp.max(jnp.abs(qd_f) / v_cap)
        reach = jnp.all(profiles.reachable(q_f - p.q0, jnp.zeros_like(q_f), qd_f, T_total, v_cap, a_cap))
        c_t, c_b = _clearances_of_q_soa(p, Tb, q_f[:, None])
        w = kinematics.manipulability(arm, q_f)
        feasible = ok & (rho <= 1.0) & reach & (jnp.minimum(c_t[0], c_b[0]) > 0)
        bad = rho + p.w_min / jnp.maximum(w, 1e-12)
        # Any feasible candidate beats every infeasible one; among those, a
        # converged IK first, then reachability.
        bad = bad + jnp.where(feasible, 0.0, 1e3) + jnp.where(ok, 0.0, 1e4) + jnp.where(reach, 0.0, 1e2)
        cs = CaptureState(i, q_f, qd_f, ok, it, res, feasible)
        return cs, jnp.where(jnp.isfinite(bad), bad, jnp.inf)

    arm_ik = _capture_arm(p)
    cands, bad = jax.vmap(candidate)(i_all, q_init)
    best = jnp.argmin(bad)
    return jax.tree_util.tree_map(lambda x: x[best], cands)


def refine_capture(
    p: PlanParams, static: PlanStatic, tl: Timeline, cap: CaptureState, q, qd, k
) -> CaptureState:
    """The capture state re-solved from the waypoint (q, q̇) at t_k: IK to
    the same grasp frame at t_f started from q, and its rates. It replaces
    ``cap`` only if it is feasible *and* reachable from (q, q̇) in
    t_f − t_k, so the guarantee of the module docstring is kept; being
    solved from where the approach has arrived, it is the configuration
    the approach leads to, where the first one (solved before any of it)
    may lie on another branch of the IK that the last segments would have
    to swing over to."""
    arm = p.arm
    v_cap, a_cap = _plan_limits(p)
    Tb, xb = _base_at(tl, cap.i_f)
    gr = _grasp_at(p, tl, cap.i_f)
    tol = (0.1 * p.tol_position, 0.1 * p.tol_attitude)
    q_f, ok, it, res = ik_dls(_capture_arm(p), Tb, gr.T, q, p.ik_damping, static.ik_iters, *tol)
    J = kinematics.jacobian(arm, Tb, q_f)
    qd_f = capture_rates(J[:, 6:], jnp.concatenate([gr.v, gr.omega]) - J[:, :6] @ xb, v_cap)
    R = (static.n_int - k) * tl.dt_int
    reach = jnp.all(profiles.reachable(q_f - q, qd, qd_f, R, v_cap, a_cap))
    c_t, c_b = _clearances_of_q_soa(p, Tb, q_f[:, None])
    good = ok & reach & (jnp.max(jnp.abs(qd_f) / v_cap) <= 1.0) & (jnp.minimum(c_t[0], c_b[0]) > 0)
    new = CaptureState(cap.i_f, q_f, qd_f, ok, it, res, cap.feasible | good)
    return jax.tree_util.tree_map(lambda n, o: jnp.where(good, n, o), new, cap)


def noisbpp_step(p: PlanParams, static: PlanStatic, tl: Timeline, cap: CaptureState, carry, xs_k):
    """One step of Algorithm 1: the waypoint (θ_k, θ̇_k) at t_k from the
    previous one ``carry`` (``lax.scan`` body; ``xs_k`` = (k, guidance row
    of t_k, key)). Returns the new carry and what the scan stacks."""
    arm, W = p.arm, p.weights
    q, qd = carry
    k, i_k, key_k = xs_k
    N = q.shape[-1]
    n_s = static.n_samples
    n_guided = n_s // 2 if static.sampling == "guided" else 0
    v_cap, a_cap = _plan_limits(p)
    T = tl.dt_int
    R = (static.n_int - k) * T  # from t_k to t_f
    wgrow = (k / static.n_int) ** W.growth
    Tb, xb = _base_at(tl, i_k)
    # The grasp frame the approach aims at: the one at t_k, but never more
    # than LEAD_ANGLE of tumble before t_f (``_aim_row``).
    i_aim = _aim_row(p, static, tl, cap, i_k)
    gr = _grasp_at(p, tl, i_aim)
    twist_gr = jnp.where(i_aim == i_k, 1.0, 0.0) * jnp.concatenate([gr.v, gr.omega])
    # Guided: a pre-grasp standing off along the approach axis (out of the
    # target), shrinking to 0 at t_f, so the hand comes in from outside.
    T_aim = _aim(p, static, gr, k)

    # Reachability of the capture state (closed form, per joint): the rate
    # interval of any waypoint position, and the reference state (row 0).
    col = _col
    ri = profiles.rate_interval_fn(col(q), col(qd), T, col(cap.q), col(cap.qd), R, col(v_cap), col(a_cap))
    seg_ref = profiles.segment(q, qd, cap.q, cap.qd, T + R, _profile_cap(p))
    q_ref, qd_ref, _ = profiles.evaluate(seg_ref, q, qd, cap.q, cap.qd, T + R, T)
    x_lo, x_hi = profiles.position_interval(q, qd, T, cap.q, cap.qd, R, v_cap, a_cap)

    # Sampling box: the seed's eq. (8) box around q + q̇T, within the joint
    # limits (eq. 6; guided: with a margin for the overshoot between
    # waypoints), narrowed to the positions from which t_f is reachable.
    half_range = 0.5 * (arm.q_max - arm.q_min)
    reach = 0.25 * a_cap * T * T
    if n_guided:
        margin = jnp.minimum(0.25 * arm.qd_max * T, 0.25 * half_range)
        b_lo, b_hi = arm.q_min + margin, arm.q_max - margin
    else:
        b_lo, b_hi = arm.q_min, arm.q_max
    # 1e-9 rad inside the reachable positions: samples clipped onto the
    # boundary would be judged reachable or not by rounding alone.
    r_lo, r_hi = jnp.maximum(x_lo + 1e-9, b_lo), jnp.minimum(x_hi - 1e-9, b_hi)
    q_lo = jnp.maximum(q + qd * T - reach, r_lo)
    q_hi = jnp.minimum(q + qd * T + reach, r_hi)
    # Where the seed's box misses the reachable set, sample the reachable set.
    miss = q_lo > q_hi
    q_lo, q_hi = jnp.where(miss, r_lo, q_lo), jnp.where(miss, r_hi, q_hi)
    q_lo, q_hi = jnp.minimum(q_lo, q_hi), jnp.maximum(q_lo, q_hi)

    q_lo, q_hi, q_ref, qd_ref = _materialise(q_lo, q_hi, q_ref, qd_ref)
    u = step_draws(key_k, n_s, n_guided, N, q.dtype)
    qs = q_lo[None] + (q_hi - q_lo)[None] * u[0, n_guided:]
    if n_guided:
        q_pred = q + qd * T
        T_ee = kinematics.forward(arm, Tb, q_pred)
        Jm0 = kinematics.jacobian(arm, Tb, q_pred)[:, 6:]
        w_pred = _limit_weights(q_pred, arm.q_min, arm.q_max)
        q_aim = q_pred + _dls(Jm0, _pose_error(T_ee, T_aim), p.ik_damping, w_pred)
        sig = 0.25 * (q_hi - q_lo) + 1e-9
        q_aim, sig = _materialise(q_aim, sig)
        gq = jnp.clip(q_aim[None] + sig[None] * u[0, :n_guided], q_lo[None], q_hi[None])
        qs = _stack_rows(gq, qs)
    qs = _stack_rows(q_ref[None], qs[1:])
    lo, hi = profiles.apply_rate_interval(ri, qs.T)
    reachable = _rows(jnp.logical_and, lo <= hi)
    cq = config_cost(p, T, bool(n_guided), qs.T, q, qd, Tb, T_aim, wgrow)
    # The reference (row 0) is always a candidate, the last resort. It is
    # the only sample that can lie outside the joint limits (the
    # minimum-acceleration profile to the capture state can overshoot
    # them), and there it is only the last resort: JOINT_LIMIT on 1,000
    # Envisat-class scenarios 6 -> 3, at N_S = 16 21 -> 11 (issue 12).
    ref_inside = jnp.all((q_ref >= arm.q_min) & (q_ref <= arm.q_max))
    reachable = reachable.at[0].set(reachable[0] & ref_inside)
    first = jnp.arange(n_s) == 0
    cq = jnp.where(jnp.isfinite(cq) & reachable, cq, jnp.where(first, 1e300, jnp.inf))
    q_k = qs[_argmin(cq)]

    # Velocities: drawn in the exact interval that keeps both the segment
    # and the rest of the way to the capture state within the limits.
    v_lo, v_hi = (x[:, 0] for x in profiles.apply_rate_interval(ri, q_k[:, None]))
    empty = v_lo > v_hi  # rounding at a boundary only (q_k passed the test)
    v_mid = jnp.clip(qd_ref, jnp.minimum(v_lo, v_hi), jnp.maximum(v_lo, v_hi))
    v_lo, v_hi = jnp.where(empty, v_mid, v_lo), jnp.where(empty, v_mid, v_hi)
    # A joint must be able to stop before its limit at θ̈_MAX (eq. 6; where
    # that leaves no rate in the interval, the interval is kept).
    v_stop_hi = jnp.sqrt(2.0 * a_cap * jnp.maximum(arm.q_max - q_k, 0.0))
    v_stop_lo = -jnp.sqrt(2.0 * a_cap * jnp.maximum(q_k - arm.q_min, 0.0))
    s_lo, s_hi = jnp.maximum(v_lo, v_stop_lo), jnp.minimum(v_hi, v_stop_hi)
    ok_stop = s_lo <= s_hi
    v_lo, v_hi = jnp.where(ok_stop, s_lo, v_lo), jnp.where(ok_stop, s_hi, v_hi)
    v_lo, v_hi = _materialise(v_lo, v_hi)
    Jfull = kinematics.jacobian(arm, Tb, q_k)
    Jb, Jm = Jfull[:, :6], Jfull[:, 6:]
    vs = v_lo[None] + (v_hi - v_lo)[None] * u[1, n_guided:]
    if n_guided:
        v_aim = _dls(Jm, twist_gr - Jb @ xb, p.ik_damping, _limit_weights(q_k, arm.q_min, arm.q_max))
        sv = 0.25 * (v_hi - v_lo) + 1e-12
        v_aim, sv = _materialise(v_aim, sv)
        gv = jnp.clip(v_aim[None] + sv[None] * u[1, :n_guided], v_lo[None], v_hi[None])
        vs = _stack_rows(gv, vs)
    vs = _stack_rows(jnp.clip(qd_ref, v_lo, v_hi)[None], vs[1:])
    cv = velocity_cost(p, T, bool(n_guided), vs.T, q, qd, q_k, Jm, Jb, xb, twist_gr, wgrow, Tb)
    cv = jnp.where(jnp.isfinite(cv), cv, jnp.inf)
    qd_k = vs[_argmin(cv)]
    if static.record:
        ee_s = jax.vmap(lambda qq: kinematics.forward(arm, Tb, qq)[:3, 3])(qs)
        return (q_k, qd_k), (q_k, qd_k, ee_s, cq, T_aim[:3, 3])
    return (q_k, qd_k), (q_k, qd_k)


def trajectory_segments(q_way, qd_way, T, qd_cap) -> profiles.Segment:
    """The profiles of the N_int segments between waypoints, (N_int, N) each."""
    return profiles.segment(q_way[:-1], qd_way[:-1], q_way[1:], qd_way[1:], T, qd_cap[None])


def _field(o, name):
    return jnp.asarray(o[name] if isinstance(o, dict) else getattr(o, name))


def joint_state(outcome, t):
    """(θ, θ̇, θ̈) of a scenario's joint trajectory at times ``t`` (s, any
    shape; clipped to [t_start, t_f]): the exact trajectory the checks judge.

    ``outcome`` is one scenario's ``Outcome``, or a row of ``run_scenarios``
    (a mapping with ``t_way``, ``q_way``, ``qd_way`` and ``qd_cap``).
    Returns arrays of shape ``t.shape + (N,)``. Before t_start the arm is at
    rest at θ(t_start)."""
    t_way, q_way, qd_way = _field(outcome, "t_way"), _field(outcome, "q_way"), _field(outcome, "qd_way")
    qd_cap = _field(outcome, "qd_cap")
    t = jnp.clip(jnp.asarray(t, t_way.dtype), t_way[0], t_way[-1])
    n_seg = t_way.shape[0] - 1
    T = t_way[1] - t_way[0]
    j = jnp.clip(jnp.floor((t - t_way[0]) / T).astype(jnp.int32), 0, n_seg - 1)
    tau = (t - t_way[j])[..., None]
    q0, v0, q1, v1 = q_way[j], qd_way[j], q_way[j + 1], qd_way[j + 1]
    seg = profiles.segment(q0, v0, q1, v1, T, jnp.broadcast_to(qd_cap, q0.shape))
    return profiles.evaluate(seg, q0, v0, q1, v1, T, jnp.broadcast_to(tau, q0.shape))


class Checks(NamedTuple):
    """Phase 5: the metrics and flags of the joint trajectory."""

    peak_qd_frac: jax.Array
    peak_qdd_frac: jax.Array
    joint_limit: jax.Array
    min_clearance: jax.Array
    min_manipulability: jax.Array
    fov_margin: jax.Array


def check_trajectory(p: PlanParams, static: PlanStatic, tl: Timeline, idx, q_way, qd_way, qd_cap) -> Checks:
    """Eqs. (6)–(8) exactly on every segment's profile; clearances and
    manipulability at ``substeps`` points per segment; the FoV over the
    whole timeline up to t_f."""
    arm = p.arm
    T = tl.dt_int
    seg = trajectory_segments(q_way, qd_way, T, qd_cap)
    v0, v1 = qd_way[:-1], qd_way[1:]
    vpk, apk = profiles.segment_peaks(seg, v0, v1)
    lo, hi = profiles.segment_range(seg, q_way[:-1], v0, q_way[1:], v1, T)
    joint_limit = jnp.any(lo < arm.q_min[None] - 1e-9) | jnp.any(hi > arm.q_max[None] + 1e-9)
    s = jnp.arange(static.substeps, dtype=q_way.dtype) / static.substeps
    q_sub = profiles.evaluate(
        jax.tree_util.tree_map(lambda x: x[:, None], seg),
        q_way[:-1, None],
        v0[:, None],
        q_way[1:, None],
        v1[:, None],
        T,
        (s * T)[None, :, None],
    )[0]
    q_fine = jnp.concatenate([q_sub.reshape(-1, q_way.shape[-1]), q_way[-1:]])
    i_start, i_f = idx[0], idx[-1]
    i_fine = i_start + jnp.round(jnp.linspace(0.0, 1.0, q_fine.shape[0]) * (i_f - i_start)).astype(jnp.int32)

    def check_point(q, i):
        Tb, _ = _base_at(tl, i)
        c_t, c_b = _clearances_of_q_soa(p, Tb, q[:, None])
        return kinematics.manipulability(arm, q), c_t[0], c_b[0]

    w_fine, ct_fine, cb_fine = jax.vmap(check_point)(q_fine, i_fine)
    # The end-effector touches the grasp fixture at t_f by design; the
    # clearance to the target body is that of the links (fixture stands proud).
    xs = tl.gres.x
    # fov_margin reads the boresight column only; XLA drops the rest of the frame.
    fov_all = jax.vmap(lambda r: los.fov_margin(los.los_frame(r), r, p.target_radius, p.fov))(xs[:, :3])
    return Checks(
        peak_qd_frac=jnp.max(vpk / arm.qd_max[None]),
        peak_qdd_frac=jnp.max(apk / arm.qdd_max[None]),
        joint_limit=joint_limit,
        min_clearance=jnp.minimum(jnp.min(ct_fine), jnp.min(cb_fine)),
        min_manipulability=jnp.min(w_fine),
        fov_margin=jnp.min(jnp.where(jnp.arange(xs.shape[0]) <= i_f, fov_all, jnp.inf)),
    )


def plan(p: PlanParams, key, static: PlanStatic) -> Outcome:
    """Plan and check one capture scenario (pure; never raises on physics)."""
    return plan_with_guidance(p, key, static)[0]


def branch_limits(p: PlanParams):
    """(q_min, q_max) the plan is built in: the joint limits, narrowed to the
    arm's IK branch (``arm.branch_margin``): a joint with a margin m > 0
    stays on the side of 0 where θ(t_start) has it, with |θ| ≥ m.

    The elbow of the default arm is singular at 0. Free, the approach
    often straightened it and bent it the other way, toward a capture
    configuration on the other branch: through the singularity (32% of
    the Envisat-class scenarios NEAR_SINGULAR) and, as the links swing, into
    the target (5%). A joint that starts within m of 0 is left free."""
    a, m = p.arm, p.branch_margin
    on = (m > 0) & (jnp.abs(p.q0) >= m)
    neg = p.q0 < 0
    q_min = jnp.where(on & ~neg, jnp.maximum(a.q_min, m), a.q_min)
    q_max = jnp.where(on & neg, jnp.minimum(a.q_max, -m), a.q_max)
    return q_min, q_max


def plan_with_guidance(p: PlanParams, key, static: PlanStatic):
    """``plan``, also returning the ``GuidanceResult`` (the base's full path).

    Under ``jit``, ``plan`` drops the long guidance history; this variant keeps
    it for the figures of a single scenario."""
    # The plan is built within the branch limits (the IK, the sampling, the
    # segments' range) and checked against the arm's own limits.
    p_check = p
    b_min, b_max = branch_limits(p)
    p = p._replace(arm=p.arm._replace(q_min=b_min, q_max=b_max))
    arm, dt = p.arm, p.guidance.dt
    tl = timeline(p, static)  # 1
    cap = capture_state(p, static, tl)  # 2
    i_start = cap.i_f - static.n_int * tl.m
    idx = i_start + tl.m * jnp.arange(static.n_int + 1, dtype=jnp.int32)  # t_1 .. t_{N_int+1}

    # 3. NOISBPP over k = 2 .. N_int (indices 1 .. N_int-1 of idx).
    ks = jnp.arange(1, static.n_int, dtype=p.q0.dtype)
    keys = jax.random.split(key, static.n_int - 1)
    qd0 = jnp.zeros_like(p.q0)

    # In N_BLOCKS blocks of equal length (the last padded with steps that
    # leave the carry alone): the capture state is refined from the
    # waypoint reached at the start of every block but the first
    # (``refine_capture``). One scan over blocks compiles the step once.
    n_steps = static.n_int - 1
    B = max(1, min(N_BLOCKS, n_steps))
    L = -(-n_steps // B)

    def blocks(x):
        x = jnp.concatenate([x, jnp.repeat(x[-1:], B * L - n_steps, axis=0)])
        return x.reshape((B, L) + x.shape[1:])

    valid = (jnp.arange(B * L) < n_steps).reshape(B, L)

    def block(state, xb):
        carry, cap = state
        b, ks_b, idx_b, keys_b, valid_b = xb
        refined = refine_capture(p, static, tl, cap, carry[0], carry[1], ks_b[0] - 1)
        cap = jax.tree_util.tree_map(lambda n, o: jnp.where(b > 0, n, o), refined, cap)

        def inner(c, x):
            c2, out = noisbpp_step(p, static, tl, cap, c, x[:3])
            return jax.tree_util.tree_map(lambda n, o: jnp.where(x[3], n, o), c2, c), out

        carry, h = jax.lax.scan(inner, carry, (ks_b, idx_b, keys_b, valid_b))
        return (carry, cap), h

    xs_b = (jnp.arange(B), blocks(ks), blocks(idx[1:-1]), blocks(keys), valid)
    (_, cap), h = jax.lax.scan(block, ((p.q0, qd0), cap), xs_b)
    hist = jax.tree_util.tree_map(lambda x: x.reshape((B * L,) + x.shape[2:])[:n_steps], h)

    # 4. The last segment ends on the capture state.
    q_way = jnp.concatenate([p.q0[None], hist[0], cap.q[None]])
    qd_way = jnp.concatenate([qd0[None], hist[1], cap.qd[None]])
    qd_cap = _profile_cap(p)

    # 5. Checks.
    chk = check_trajectory(p_check, static, tl, idx, q_way, qd_way, qd_cap)
    Tb_f, xb_f = _base_at(tl, cap.i_f)
    gr_f = _grasp_at(p, tl, cap.i_f)
    # Capture check, eqs. (1)-(4), re-evaluated from FK at t_f.
    T_ee_f = kinematics.forward(arm, Tb_f, cap.q)
    twist_f = kinematics.jacobian(arm, Tb_f, cap.q) @ jnp.concatenate([xb_f, cap.qd])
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
    gres, xs, n_total = tl.gres, tl.gres.x, tl.gres.x.shape[0] - 1
    t_way = idx.astype(q_way.dtype) * dt
    ee_way = jax.vmap(lambda q, i: kinematics.forward(arm, _base_at(tl, i)[0], q)[:3, 3])(q_way, idx)
    grasp_way = jax.vmap(lambda i: _grasp_at(p, tl, i).T[:3, 3])(idx)
    base_way = xs[jnp.clip(idx, 0, n_total), :3]
    base_vel_way = xs[jnp.clip(idx, 0, n_total), 3:]

    metrics = dict(
        delta_v=gres.delta_v,
        t_arrival=gres.t_arrival,
        t_capture=cap.i_f.astype(q_way.dtype) * dt,
        pos_error=pos_err,
        att_error_deg=jnp.rad2deg(att_err),
        vel_error=vel_err,
        rate_error_deg_s=jnp.rad2deg(rate_err),
        min_manipulability=chk.min_manipulability,
        peak_qd_frac=chk.peak_qd_frac,
        peak_qdd_frac=chk.peak_qdd_frac,
        min_keep_out_h=gres.min_keep_out_h,
        min_clearance=chk.min_clearance,
        fov_margin_deg=jnp.rad2deg(chk.fov_margin),
        ik_iters=cap.ik_iters,
        ik_residual=cap.ik_residual,
        saturation_frac=gres.saturation_frac,
    )
    traj = dict(
        t_way=t_way,
        q_way=q_way,
        qd_way=qd_way,
        qd_cap=qd_cap,
        ee_way=ee_way,
        grasp_way=grasp_way,
        base_way=base_way,
        base_vel_way=base_vel_way,
        station=tl.station,
    )
    finite = jnp.all(jnp.array([jnp.all(jnp.isfinite(v)) for v in traj.values()]))
    finite = finite & jnp.all(jnp.isfinite(jnp.array([metrics[k] for k in metrics if k != "t_arrival"])))
    timeout = (~gres.arrived) | (gres.t_arrival > p.t_max)

    bits = {
        "BASE_TIMEOUT": timeout,
        "KEEP_OUT": gres.min_keep_out_h < 0,
        "ARM_COLLISION": chk.min_clearance < 0,
        "IK_FAILED": ~cap.ik_ok,
        "CAPTURE_MISS": miss,
        "JOINT_LIMIT": chk.joint_limit,
        "NONFINITE": ~finite,
        "JOINT_RATE": chk.peak_qd_frac > 1.0 + 1e-9,
        "JOINT_ACCEL": chk.peak_qdd_frac > 1.0 + 1e-9,
        "NEAR_SINGULAR": chk.min_manipulability < p.w_min,
        "FOV_LOST": chk.fov_margin < 0,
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
