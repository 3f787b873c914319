"""The planner's inputs: the traced numbers of one scenario (``PlanParams``,
``Weights``), its static structure (``PlanStatic``), and the joint limits the
plan is built in (``branch_limits``; ``plan_limits`` and ``profile_cap``, the
fractions of eqs. (7)–(8) that the segments are built for).

Static structure, traced numbers: N_S, N_int, the iteration counts, the
sampling and station modes are static (one compiled program each); every
mass, gain, limit, tolerance and dispersed value is a traced array.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp

from .. import guidance, kinematics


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
    base_mass: jax.Array  # () chaser base mass, kg (arm dynamics)
    base_inertia: jax.Array  # (3, 3) chaser base inertia about its CoM, body axes, kg m²
    base_force_max: jax.Array  # () largest force per body axis the base's actuators give, N
    base_torque_max: jax.Array  # () largest torque per body axis, N m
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
    jerk_window: jax.Array  # () τ of the jerk-limited profiles, s (``static.jerk``; 0 without)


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
    replan_steps: int = 0  # re-plan every this many Δt_int (``knowledge``); 0: one plan at t_start
    dynamics: bool = False  # JOINT_TORQUE and BASE_REACTION checks (``checks``)
    jerk: bool = False  # jerk-limited profiles (``arm.qddd_max``; ``primitive_goal``)
    free_floating: bool = False  # the base floats over the arm phase (``chaser.mode``; ``floating``)
    cloud_f32: bool = False  # the configuration cloud's costs in float32 (``planner.cloud_precision``)


CAP_SLACK = 1e-6  # the profiles' rate cap is this much (relative) above the tests' rate limit


def plan_limits(p: PlanParams):
    """(rate, acceleration) limits the plan's reachability tests use, (N,) each.

    The segment profiles are built with a rate cap ``CAP_SLACK`` above the
    tests' rate (``profile_cap``): a waypoint pair that the tests accept
    exactly on their boundary (a joint cruising at the rate limit through a
    whole segment) then has a well-conditioned profile, instead of one
    whose acceleration is a ratio of two rounding errors."""
    return p.limit_margin * p.arm.qd_max, p.limit_margin * p.arm.qdd_max


def primitive_goal(p: PlanParams, static: PlanStatic, q_f, qd_f, R):
    """Where the planned segments must arrive, and in what time, for the
    arm to be at (q_f, q̇_f) after R: with jerk-limited profiles
    (``static.jerk``), the primitive's goal (q_f − q̇_f τ/2, in R − τ) whose
    moving average over τ ends on the state (``profiles`` module, jerk
    limit); without, the state itself in R."""
    if not static.jerk:
        return q_f, R
    return q_f - 0.5 * p.jerk_window * qd_f, R - p.jerk_window


def profile_cap(p: PlanParams):
    return (1.0 + CAP_SLACK) * p.limit_margin * p.arm.qd_max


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
