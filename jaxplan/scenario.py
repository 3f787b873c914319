"""The built-in default scenario, and its conversion to model inputs.

Each section is a frozen dataclass whose field defaults are the built-in
scenario; every field carries its unit and the source or reasoning for its
value (``metadata["unit"]``, ``metadata["doc"]``). Vectors are tuples in LVLH
(m, m/s) or body axes as noted.

Geometry of the default capture (all distances from the target's CoM):

- the target is a 4 m-class satellite body, bounding sphere 2.0 m, with a
  grapple fixture 1.8 m from its CoM on the body +x face;
- the keep-out zone is a 4.0 m sphere (bounding sphere + 2 m margin);
- the station is 5.5 m from the target: on V-bar (−y) as written, and by
  default (``guidance.station_mode: facing``) at that distance along the
  direction the tumbling grasp point faces most often in the capture
  window; the chaser is a 1.5 m cube, so its front face is at 4.75 m,
  outside the keep-out zone;
- the 7-joint S-R-S arm is mounted on the front face; its shoulder centre is
  4.4 m from the target's CoM and it reaches 4.1 m, so the grasp point
  (at 2.6–6.2 m from the shoulder as the target tumbles) is inside the
  workspace for part of every tumble period: the capture instant is chosen
  there (SPEC §2.4).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import jax.numpy as jnp
import numpy as np

from .dynamics import BOOM_DENSITY, HOUSING_MASS, rod_links
from .guidance import GuidanceGrid, GuidanceParams, make_grid, whole_multiple
from .kinematics import Arm

__all__ = [
    "Orbit",
    "Chaser",
    "Target",
    "ArmConfig",
    "ARM_PRESETS",
    "ARM_JOINT_KEYS",
    "ARM_JOINT_DEFAULTS",
    "custom_arm",
    "Guidance",
    "Scenario",
    "default_scenario",
    "guidance_params",
    "guidance_grid",
    "make_arm",
    "plan_inputs",
    "plan_params",
    "plan_static",
    "scenario_values",
    "dispersible_keys",
    "key_info",
    "get_value",
    "set_value",
    "STATIC_KEYS",
]

MU_EARTH = 3.986004418e14  # m³/s², EGM96/WGS-84
R_EARTH = 6378137.0  # m, WGS-84 equatorial radius


def _f(default, unit, doc):
    return field(default=default, metadata={"unit": unit, "doc": doc})


@dataclass(frozen=True)
class Orbit:
    n: float = _f(
        math.sqrt(MU_EARTH / (R_EARTH + 700e3) ** 3),
        "rad/s",
        "Mean motion of the target's circular orbit. Default: 700 km LEO "
        "(sqrt(mu/a^3), a = R_E + 700 km; about 1.06e-3 rad/s, period 98.8 min), "
        "Envisat-like altitude.",
    )


@dataclass(frozen=True)
class Chaser:
    mass: float = _f(400.0, "kg", "Chaser mass m_c (constant, seed §2). A few-hundred-kg servicer.")
    f_max: float = _f(
        4.0,
        "N",
        "Maximum thrust per axis F_MAX (eq. 5). 4 N cold-gas/monoprop class; u_MAX = F_MAX/m_c = 0.01 m/s^2.",
    )
    r0: tuple = _f(
        (10.0, -50.0, 5.0),
        "m",
        "Initial base position in LVLH: 51.2 m from the target, behind it on "
        "V-bar with radial and cross-track offsets (seed: d <= 100 m).",
    )
    v0: tuple = _f((0.0, 0.0, 0.0), "m/s", "Initial base velocity in LVLH.")
    fov_deg: float = _f(
        60.0,
        "deg",
        "Full cone angle of the navigation sensor (boresight = base x). The "
        "2 m target sphere subtends 2*asin(2/5.5) = 42.6 deg at the station.",
    )
    half_size: float = _f(0.75, "m", "Half the side of the cubic chaser body (1.5 m cube).")
    inertia: tuple = _f(
        ((150.0, 0.0, 0.0), (0.0, 150.0, 0.0), (0.0, 0.0, 150.0)),
        "kg m^2",
        "Inertia of the chaser base about its centre of mass, body axes (arm dynamics, SPEC §2.7): "
        "a uniform 400 kg cube of 1.5 m, m s^2/6. SPART's free-floating example has "
        "diag(700, 1621, 1621) on a 1,579 kg base.",
    )
    torque_max: float = _f(
        6.0,
        "N m",
        "Largest torque per body axis the base's actuators give to hold its attitude while the "
        "arm moves (BASE_REACTION, planner.dynamics_checks): a couple of two f_max thrusters "
        "on opposite faces of the 1.5 m cube, 2 * 4 N * 0.75 m. Reaction wheels of a "
        "400 kg bus give 0.1-0.2 N m, the CMGs of agile 1 t satellites tens of N m.",
    )
    mode: str = _f(
        "free-flying",
        "-",
        "The base over the arm phase: free-flying (the seed's hypothesis: thrusters and attitude "
        "control hold its path and LOS attitude whatever the arm does; BASE_REACTION says whether "
        "they can) or free-floating (both off: the base moves by conservation of momentum, the "
        "plan accounts for it, and eqs. (1)-(4), the clearances and the FoV are judged on the base "
        "integrated along the flown trajectory; planner.floating, docs/models.md).",
    )


@dataclass(frozen=True)
class Target:
    inertia: tuple = _f(
        ((150.0, 0.0, 0.0), (0.0, 200.0, 0.0), (0.0, 0.0, 250.0)),
        "kg m^2",
        "Inertia in body axes, triaxial (centre of the SPEC §3.1 dispersion example).",
    )
    q0: tuple = _f((0.0, 0.0, 0.0, 1.0), "-", "Initial attitude LVLH -> body, scalar-last.")
    omega0: tuple = _f(
        (0.005, 0.005, 0.034),
        "rad/s",
        "Initial body rate: 1.99 deg/s, mostly about the major axis (a stable "
        "flat spin). Envisat's 2013 rate was 2.67 deg/s (Kucharski et al. 2014).",
    )
    radius: float = _f(2.0, "m", "Bounding-sphere radius of the target (field of view).")
    body_radius: float = _f(
        1.5,
        "m",
        "Collision sphere of the target's main body (arm clearance); the grapple "
        "fixture at 1.8 m stands 0.3 m proud of it.",
    )
    keep_out: tuple = _f(
        (4.0, 4.0, 4.0),
        "m",
        "Keep-out ellipsoid semi-axes in LVLH: bounding sphere + 2 m margin.",
    )
    grasp_position: tuple = _f(
        (1.8, 0.0, 0.0),
        "m",
        "Grasp point p_gr in body axes: a grapple fixture on the +x face, "
        "perpendicular to the default spin axis (body z), so that it passes the "
        "chaser once per tumble period (on the spin axis it would never come "
        "within reach).",
    )
    grasp_rotation: tuple = _f(
        ((0.0, 0.0, -1.0), (0.0, 1.0, 0.0), (1.0, 0.0, 0.0)),
        "-",
        "Grasp frame -> body rotation R_gr (columns x, y, z of the grasp frame in "
        "body axes); its z axis points into the target (-x body), the direction "
        "the end-effector approaches along.",
    )


_PI2 = math.pi / 2
_SRS7_DH = (
    (0.35, 0.0, -_PI2, 0.0),
    (0.0, 0.0, _PI2, 0.0),
    (1.8, 0.0, _PI2, 0.0),
    (0.0, 0.0, -_PI2, 0.0),
    (1.8, 0.0, -_PI2, 0.0),
    (0.0, 0.0, _PI2, 0.0),
    (0.3, 0.0, 0.0, 0.0),
)


def _nested(a) -> tuple:
    """Nested tuples of an array, rounded to 1e-12 (no 1e-17 of rounding noise
    in the defaults)."""
    a = np.round(np.asarray(a, dtype=float), 12) + 0.0
    return tuple(_nested(x) for x in a) if a.ndim > 1 else tuple(float(x) for x in a)


_SRS7_LINKS = rod_links(_SRS7_DH)
# The joint torque limit (``arm.tau_max``): SSRMS's 2,332 N m (Nguyen & Hughes
# 1994) scaled by dynamic similarity to this arm: torque ~ m L^2 qdd, with
# the links' mass ~ s and their length ~ s (s = 1.8/5, the booms' ratio,
# ``dynamics.rod_links``) at the same joint acceleration: 2332 s^3 = 109 N m.
TAU_MAX = round(2332.0 * 0.36**3)


@dataclass(frozen=True)
class ArmConfig:
    preset: str = _f(
        "srs7",
        "",
        "The named arm whose values fill every arm key the file does not give: "
        "'srs7' (the built-in 7-joint arm, below) or 'none' (an arm of your own). "
        "Default: 'srs7', or 'none' when the file gives an arm.dh whose number of "
        "rows is not srs7's 7 (write 'none' for a 7-joint arm of your own). For 'none', the "
        "per-joint keys not given take defaults defined for any number of joints "
        "(ARM_JOINT_DEFAULTS): the SSRMS limits +-4.712 rad, 0.1 rad/s and 0.05 "
        "rad/s^2 on every joint, branch_margin 0 (every joint free), tau_max 109 N m, "
        "the links' masses and inertias from the DH table (jaxplan.dynamics.rod_links), "
        "and q0 at the middle of [q_min, q_max].",
    )
    dh: tuple = _f(
        _SRS7_DH,
        "m, m, rad, rad",
        "Standard DH rows (d, a, alpha, theta_offset) of a 7-joint "
        "spherical-shoulder/elbow/spherical-wrist arm (the KUKA iiwa "
        "kinematic pattern), booms of 1.8 m; reach 4.1 m from the shoulder "
        "centre with the tool.",
    )
    mount: tuple = _f(
        ((0.0, 0.0, 1.0, 0.75), (0.0, -1.0, 0.0, 0.0), (1.0, 0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 1.0)),
        "m",
        "Base body -> DH frame 0 (4x4): on the front face (x = +0.75 m), joint-1 axis along the boresight.",
    )
    tool: tuple = _f(
        ((1.0, 0.0, 0.0, 0.0), (0.0, 1.0, 0.0, 0.0), (0.0, 0.0, 1.0, 0.2), (0.0, 0.0, 0.0, 1.0)),
        "m",
        "Last DH frame -> end-effector (4x4): a 0.2 m grapple end-effector.",
    )
    q0: tuple = _f(
        (0.0, 0.6, 0.0, -1.8, 0.0, 0.6, 0.0),
        "rad",
        "Initial joint angles: folded (elbow bent 103 deg), away from the elbow singularity at q4 = 0.",
    )
    q_min: tuple = _f(
        (-4.712,) * 7,
        "rad",
        "Lower joint limits: +-270 deg as on SSRMS (Nguyen & Hughes 1994).",
    )
    q_max: tuple = _f((4.712,) * 7, "rad", "Upper joint limits (SSRMS, +-270 deg).")
    qd_max: tuple = _f(
        (0.1,) * 7,
        "rad/s",
        "Joint-rate limits. SSRMS has 0.0698 rad/s on 7 m booms; at 0.1 rad/s "
        "this 4 m arm's tip speed stays under 0.4 m/s, SSRMS's unloaded tip "
        "speed, and the wrist can follow a 2.7 deg/s (0.047 rad/s) tumble.",
    )
    qdd_max: tuple = _f(
        (0.05,) * 7,
        "rad/s^2",
        "Joint-acceleration limits: full rate in 2 s.",
    )
    qddd_max: tuple = _f(
        (0.0,) * 7,
        "rad/s^3",
        "Joint-jerk limits (issue 23), 0 on every joint: none (the bang-bang acceleration profiles). "
        "Given (> 0 on every joint), the arm executes the moving average over tau = max_i "
        "2 qdd_max,i / qddd_max,i of the planned profiles: double-S rates, continuous accelerations "
        "and torques, |jerk| <= qddd_max wherever JOINT_ACCEL holds, eqs. (7)-(8) exactly; tau must "
        "be < planner.dt_int. campaigns/envisat-jerk.yaml uses 0.1 (tau = 1 s): docs/models.md.",
    )
    link_radius: float = _f(0.1, "m", "Radius of the capsules that model the links (collision checks).")
    link_mass: tuple = _f(
        _nested(_SRS7_LINKS[0]),
        "kg",
        "Mass of each link i (moves with joint i; arm dynamics, SPEC §2.7). Default: "
        f"jaxplan.dynamics.rod_links of arm.dh: joint i's housing ({HOUSING_MASS:.1f} kg) and a "
        f"boom of {BOOM_DENSITY:.0f} kg/m along the link, the SSRMS-type arm of Int. J. Aerospace "
        "Eng. 2019 (art. 2679152, table 2) scaled to 1.8 m booms (s = 0.36, same section); "
        "166.6 kg in all. For arm.preset none, the same rule on the file's DH table.",
    )
    link_com: tuple = _f(
        _nested(_SRS7_LINKS[1]),
        "m",
        "Centre of mass of each link in its DH frame i, one (x, y, z) row per joint. Default: rod_links.",
    )
    link_inertia: tuple = _f(
        _nested(_SRS7_LINKS[2]),
        "kg m^2",
        "Inertia of each link about its centre of mass, in DH frame i's axes, one 3x3 per joint "
        "(symmetric positive definite, principal moments within the triangle inequality). Default: "
        "rod_links (uniform rods of radius 0.05 m).",
    )
    tau_max: tuple = _f(
        (float(TAU_MAX),) * 7,
        "N m",
        "Joint torque limits tau_MAX,i (JOINT_TORQUE, planner.dynamics_checks): SSRMS's 2,332 N m "
        "joint effort (Nguyen & Hughes 1994) scaled by dynamic similarity (torque ~ m L^2 qdd, "
        "links' mass and length ~ s = 0.36): 2332 s^3 = 109 N m on every joint.",
    )
    branch_margin: tuple = _f(
        (0.0, 0.0, 0.0, 0.15, 0.0, 0.0, 0.0),
        "rad",
        "IK branch: the plan keeps each joint with a margin m > 0 on the side of "
        "0 where arm.q0 has it, with |q| >= m (as an industrial arm's status bits "
        "fix its branch); 0: the joint is free. This arm's elbow (joint 4) is "
        "singular at 0, and a plan that crosses it flips the elbow through the "
        "singularity: on 200 Envisat-class scenarios (seed 1201), 0.15 rad gave "
        "99.0% success and NEAR_SINGULAR 0.5%, against 94% and 32% with the elbow "
        "free, 97% at 0.3 rad. A joint whose |q0| < m is left free.",
    )


# The named arms (``arm.preset``): each gives every arm key.
ARM_PRESETS = {"srs7": ArmConfig()}

# Keys with one value per joint (per DH row).
ARM_JOINT_KEYS = (
    "q0",
    "q_min",
    "q_max",
    "qd_max",
    "qdd_max",
    "qddd_max",
    "branch_margin",
    "tau_max",
    "link_mass",
    "link_com",
    "link_inertia",
)
# Of those, the ones that the arm's DH table gives for an arm of your own
# (``dynamics.rod_links``).
ARM_LINK_KEYS = ("link_mass", "link_com", "link_inertia")

# An arm of your own (``arm.preset: none``): the value of each per-joint key
# the file does not give, on every joint. The limits are SSRMS's range
# (Nguyen & Hughes 1994) and the built-in arm's rate and acceleration, which
# suit booms of a few metres; ``q0`` is the middle of [q_min, q_max]
# (``custom_arm``).
ARM_JOINT_DEFAULTS = {
    "q_min": -4.712,
    "q_max": 4.712,
    "qd_max": 0.1,
    "qdd_max": 0.05,
    "qddd_max": 0.0,
    "branch_margin": 0.0,
    "tau_max": float(TAU_MAX),
}


def custom_arm(dh: tuple, given: dict) -> ArmConfig:
    """The ``arm.preset: none`` arm of a DH table: the keys ``given`` (already
    converted), and for each per-joint key not given its value from
    ``ARM_JOINT_DEFAULTS`` on every row; the links' inertial parameters
    from the DH table (``dynamics.rod_links``); ``q0`` defaults to the middle of the
    limits (or 0 where they do not have one value per row: the length check
    then names the key that is wrong)."""
    n = len(dh)
    v = {k: (x,) * n for k, x in ARM_JOINT_DEFAULTS.items()}
    if np.asarray(dh).ndim == 2 and np.asarray(dh).shape[1] == 4:  # else validation names arm.dh
        v.update(zip(ARM_LINK_KEYS, (_nested(x) for x in rod_links(dh)), strict=True))
    v.update({k: x for k, x in given.items() if k != "preset"})
    if "q0" not in given:
        lo, hi = v["q_min"], v["q_max"]
        mid = len(lo) == len(hi) == n
        v["q0"] = tuple(0.5 * (a + b) for a, b in zip(lo, hi, strict=True)) if mid else (0.0,) * n
    return dataclasses.replace(ArmConfig(), preset="none", dh=dh, **{k: x for k, x in v.items() if k != "dh"})


@dataclass(frozen=True)
class Guidance:
    dt: float = _f(1.0, "s", "Guidance step (thrust held constant, exact ZOH).")
    dt_lqr: float = _f(
        5.0,
        "s",
        "Interval between Q, R, K updates (a multiple of dt). The closed-loop "
        "time constant is >= 11 s at the smallest d, so 5 s tracks it.",
    )
    station: tuple = _f(
        (0.0, -5.5, 0.0),
        "m",
        "Final base position d_r on V-bar (an equilibrium of CW): 5.5 m behind the target.",
    )
    station_mode: str = _f(
        "facing",
        "-",
        "'facing': hold at |station| along the direction the tumbling grasp "
        "point faces most often during the expected capture window "
        "(planner.select_station); 'fixed': at station.",
    )
    k_p: float = _f(
        1e-2,
        "1/s^2",
        "APF gain. Measured on 200 starts uniform in the 30-100 m shell: "
        "5e-3 let 3 starts on the far side (the anti-corridor line is a "
        "saddle of U) cross the keep-out zone, 1e-2 none, for +4% median "
        "delta-v (`jaxplan guidance --batch 200`).",
    )
    k_h: float = _f(1.0, "-", "Width of the APF's Gaussian ridge, in units of h.")
    d_min: float = _f(0.1, "m", "Lower clamp of d in eqs. (20)-(21) (R stays regular).")
    tol_r: float = _f(0.05, "m", "Arrival tolerance on the distance to the station.")
    tol_v: float = _f(0.005, "m/s", "Arrival tolerance on the base speed.")
    t_max: float = _f(1500.0, "s", "Time allowed to reach the station (BASE_TIMEOUT).")
    adaptive: bool = _f(True, "-", "Adaptive Q/R of eqs. (18)-(21); False freezes them at d0.")
    gain_nodes: int = _f(
        64,
        "-",
        "LQR gain schedule: exact CARE solutions at nodes of a table, cubic Hermite in "
        "between (relative error in K < 3e-7 at 64). In a campaign that does not disperse "
        "orbit.n, one table over ln(alpha/beta') serves every scenario of a batch (rho/n^4 "
        "in [e^-20, e^50]: 468 nodes at 64, twice as many at 128; docs/models.md); "
        "else each scenario has its own, this many nodes in ln d over [d_min, d0]. 0 solves "
        "the CARE at every update (about 7x slower guidance, same law).",
    )


@dataclass(frozen=True)
class PlannerWeights:
    """Weights of NOISBPP's multi-objective costs.

    Tuned for starved sampling (issue 13, docs/tuning.md): at N_S = 16,
    ``jaxplan tune`` (1000 training scenarios) raised held-out Envisat-class
    success from 98.2% to 99.6% (4000 rows, McNemar p = 6e-10), and 98.1%
    to 99.4% on seed 1301 (p = 2e-4), mostly by a weaker pose pull
    (position 10 -> 2.8) and a stronger twist and clearance term; those
    values are ``campaigns/envisat-ns16-tuned.yaml``. They are not the
    defaults: at the default N_S = 256 they beat these on no campaign with
    significance (Envisat-class 99.5% -> 99.6%, p = 0.75; 2.7-4 deg/s
    tumbles 95.2% -> 94.8%, p = 0.19; 2000 rows each).
    """

    position: float = _f(10.0, "1/m", "End-effector position error to the grasp point at t_k.")
    orientation: float = _f(3.0, "1/rad", "End-effector orientation error to the grasp frame at t_k.")
    joint_limit: float = _f(1.0, "-", "Joint-limit proximity, sum of ((q - mid)/half_range)^8.")
    manipulability: float = _f(0.1, "-", "Singularity avoidance, w_min / w.")
    clearance: float = _f(1.0, "-", "Arm-to-target/base proximity, exp(-clearance / 0.1 m).")
    velocity: float = _f(10.0, "s/m", "End-effector twist error to the grasp frame's at t_k.")
    velocity_limit: float = _f(1.0, "-", "Joint-rate-limit proximity, sum of (qd/qd_max)^8.")
    acceleration: float = _f(1.0, "-", "(peak |qdd| / qdd_max)^2 of the Hermite segment.")
    growth: float = _f(2.0, "-", "Pose and velocity weights grow as (k/N_int)^growth toward t_f.")


@dataclass(frozen=True)
class Planner:
    n_samples: int = _f(256, "-", "N_S, samples per step for configurations and for velocities.")
    dt_int: float = _f(5.0, "s", "Delta t_int between waypoints (a multiple of guidance.dt).")
    n_int: int = _f(24, "-", "N_int, number of intervals (waypoints t_1 .. t_{N_int+1}).")
    weights: PlannerWeights = field(default_factory=PlannerWeights)
    ik_iters: int = _f(60, "-", "Damped-least-squares IK iterations (fixed count).")
    ik_damping: float = _f(0.05, "-", "DLS damping lambda.")
    standoff: float = _f(
        2.0,
        "m",
        "Guided mode: pre-grasp stand-off along the approach axis at t_start, "
        "shrinking linearly to 0 at t_f. Over 200 dispersed scenarios: "
        "arm collisions 69 without it, 31 at 1 m, 18 at 2 m.",
    )
    sampling: str = _f(
        "guided",
        "-",
        "'guided': half the samples around the DLS step toward the grasp frame "
        "(the seed's optimal-guided exploration); 'uniform': the plain algorithm.",
    )
    cloud_precision: str = _f(
        "float64",
        "-",
        "Precision of the NOISBPP configuration cloud's costs: 'float64', or 'float32' "
        "(planner.plan x1.08-1.23 on the bench campaign, medians of alternating rounds; the "
        "same success and failure bits on 8,000 paired scenarios, 2,000 each of the Envisat "
        "class and the fast tumbles; the draws, the arg-min, the velocity cloud and every "
        "check stay float64: docs/scaling.md).",
    )
    w_min: float = _f(0.05, "m^3", "Manipulability below which NEAR_SINGULAR is flagged.")
    dynamics_checks: bool = _f(
        False,
        "-",
        "Check the arm's dynamics on the whole joint trajectory (SPEC §2.7): JOINT_TORQUE "
        "against arm.tau_max and BASE_REACTION against chaser.f_max and chaser.torque_max, "
        "with the peaks as metrics. Off by default: the seed's free-flying hypothesis (the "
        "base holds its pose whatever the arm does) is today's default, and at the default "
        "chaser the base cannot hold against this arm (docs/failures.md).",
    )
    limit_margin: float = _f(
        0.99,
        "-",
        "The joint trajectory is built for this fraction of qd_max and qdd_max "
        "(eqs. 7-8), and checked against the limits themselves: headroom for "
        "rounding at the boundary of the reachable set. In (0, 1].",
    )


@dataclass(frozen=True)
class Capture:
    tol_position: float = _f(0.01, "m", "Eq. (1) tolerance (SPEC §2.5).")
    tol_attitude_deg: float = _f(1.0, "deg", "Eq. (2) tolerance.")
    tol_velocity: float = _f(0.01, "m/s", "Eq. (3) tolerance.")
    tol_rate_deg_s: float = _f(0.5, "deg/s", "Eq. (4) tolerance.")
    window: tuple = _f(
        (0.0, 600.0),
        "s",
        "Capture-instant window, after the earliest instant t_arrival + N_int*dt_int; "
        "t_f minimises the grasp-to-shoulder distance in it. 600 s covers a "
        "full tumble period down to 0.6 deg/s; over 200 dispersed scenarios it "
        "captured 85 against 67 with 200 s.",
    )
    fixed: bool = _f(False, "-", "True: t_f = earliest instant + window[0] (no search).")


@dataclass(frozen=True)
class Scenario:
    orbit: Orbit = field(default_factory=Orbit)
    chaser: Chaser = field(default_factory=Chaser)
    target: Target = field(default_factory=Target)
    arm: ArmConfig = field(default_factory=ArmConfig)
    guidance: Guidance = field(default_factory=Guidance)
    planner: Planner = field(default_factory=Planner)
    capture: Capture = field(default_factory=Capture)

    def replace(self, **sections) -> Scenario:
        """Copy with some keys changed: ``replace(guidance={"k_p": 1e-3})``."""
        new = {}
        for name, changes in sections.items():
            new[name] = dataclasses.replace(getattr(self, name), **changes)
        return dataclasses.replace(self, **new)


def default_scenario() -> Scenario:
    """The built-in default scenario (see the module docstring)."""
    return Scenario()


def _a(x):
    return jnp.asarray(np.asarray(x, dtype=float))


def guidance_grid(s: Scenario) -> GuidanceGrid:
    g = s.guidance
    return make_grid(g.dt, g.dt_lqr, g.t_max, g.gain_nodes)


def guidance_params(s: Scenario) -> GuidanceParams:
    """Traced guidance inputs of a scenario."""
    g = s.guidance
    return GuidanceParams(
        n=_a(s.orbit.n),
        u_max=_a(s.chaser.f_max / s.chaser.mass),
        r0=_a(s.chaser.r0),
        v0=_a(s.chaser.v0),
        station=_a(g.station),
        keep_out=_a(s.target.keep_out),
        k_p=_a(g.k_p),
        k_h=_a(g.k_h),
        d_min=_a(g.d_min),
        dt=_a(g.dt),
        tol_r=_a(g.tol_r),
        tol_v=_a(g.tol_v),
        adaptive=jnp.asarray(bool(g.adaptive)),
    )


def make_arm(s: Scenario) -> Arm:
    """The ``kinematics.Arm`` of a scenario."""
    a = s.arm
    dh = np.asarray(a.dh, dtype=float)
    return Arm(
        d=_a(dh[:, 0]),
        a=_a(dh[:, 1]),
        alpha=_a(dh[:, 2]),
        theta_offset=_a(dh[:, 3]),
        T_mount=_a(a.mount),
        T_tool=_a(a.tool),
        q_min=_a(a.q_min),
        q_max=_a(a.q_max),
        qd_max=_a(a.qd_max),
        qdd_max=_a(a.qdd_max),
        link_mass=_a(a.link_mass),
        link_com=_a(a.link_com),
        link_inertia=_a(a.link_inertia),
        tau_max=_a(a.tau_max),
    )


# Keys that set the compiled structure (shapes, loop counts, the time grid):
# they may be swept (one compilation per value) but not dispersed.
STATIC_KEYS = frozenset(
    {
        "guidance.dt",
        "guidance.dt_lqr",
        "guidance.t_max",
        "guidance.gain_nodes",
        "planner.n_samples",
        "planner.n_int",
        "planner.dt_int",
        "planner.ik_iters",
        "capture.window",
    }
)


def _leaves(obj, prefix=""):
    for f in dataclasses.fields(obj):
        v = getattr(obj, f.name)
        key = f"{prefix}{f.name}"
        if dataclasses.is_dataclass(v):
            yield from _leaves(v, key + ".")
        else:
            yield key, f, v


def key_info(s: Scenario) -> dict:
    """Every dotted scenario key -> (value, unit, doc)."""
    return {k: (v, f.metadata.get("unit", ""), f.metadata.get("doc", "")) for k, f, v in _leaves(s)}


def get_value(s: Scenario, key: str):
    """The value of a dotted key (``KeyError`` if there is none)."""
    obj = s
    for part in key.split("."):
        if not dataclasses.is_dataclass(obj) or part not in {f.name for f in dataclasses.fields(obj)}:
            raise KeyError(key)
        obj = getattr(obj, part)
    return obj


def set_value(s: Scenario, key: str, value) -> Scenario:
    """Copy of ``s`` with one dotted key changed (no validation)."""
    head, _, rest = key.partition(".")
    if not rest:
        return dataclasses.replace(s, **{head: value})
    return dataclasses.replace(s, **{head: set_value(getattr(s, head), rest, value)})


def dispersible_keys(s: Scenario) -> list[str]:
    """Numeric keys that are traced numbers of the planner (may be dispersed)."""
    return [
        k
        for k, _, v in _leaves(s)
        if k not in STATIC_KEYS and not isinstance(v, bool | str | int) and k != "arm.dh"
    ]


def scenario_values(s: Scenario) -> dict:
    """The dispersible numbers of a scenario: dotted key -> float64 array."""
    return {k: np.asarray(get_value(s, k), dtype=float) for k in dispersible_keys(s)}


def plan_params(s: Scenario, v: dict):
    """``PlanParams`` from a scenario and its numbers ``v`` (``scenario_values``
    with any of them replaced by drawn values). Pure JAX in ``v``: it is traced
    under ``jit``/``vmap`` so that the dispersions are drawn on the device and
    reach the planner exactly as stored. Bools, strings and the DH table come
    from ``s``."""
    from .planner import PlanParams, Weights

    def a(key):
        return jnp.asarray(v[key])

    g, c = s.guidance, s.capture
    dh = np.asarray(s.arm.dh, dtype=float)
    q = a("target.q0")
    gp = GuidanceParams(
        n=a("orbit.n"),
        u_max=a("chaser.f_max") / a("chaser.mass"),
        r0=a("chaser.r0"),
        v0=a("chaser.v0"),
        station=a("guidance.station"),
        keep_out=a("target.keep_out"),
        k_p=a("guidance.k_p"),
        k_h=a("guidance.k_h"),
        d_min=a("guidance.d_min"),
        dt=_a(g.dt),
        tol_r=a("guidance.tol_r"),
        tol_v=a("guidance.tol_v"),
        adaptive=jnp.asarray(bool(g.adaptive)),
    )
    arm = Arm(
        d=_a(dh[:, 0]),
        a=_a(dh[:, 1]),
        alpha=_a(dh[:, 2]),
        theta_offset=_a(dh[:, 3]),
        T_mount=a("arm.mount"),
        T_tool=a("arm.tool"),
        q_min=a("arm.q_min"),
        q_max=a("arm.q_max"),
        qd_max=a("arm.qd_max"),
        qdd_max=a("arm.qdd_max"),
        link_mass=a("arm.link_mass"),
        link_com=a("arm.link_com"),
        link_inertia=a("arm.link_inertia"),
        tau_max=a("arm.tau_max"),
    )
    w = s.planner.weights
    return PlanParams(
        guidance=gp,
        arm=arm,
        q0=a("arm.q0"),
        branch_margin=a("arm.branch_margin"),
        inertia=a("target.inertia"),
        tq0=q / jnp.linalg.norm(q),
        omega0=a("target.omega0"),
        grasp_p=a("target.grasp_position"),
        grasp_R=a("target.grasp_rotation"),
        target_radius=a("target.radius"),
        body_radius=a("target.body_radius"),
        base_half=a("chaser.half_size"),
        base_mass=a("chaser.mass"),
        base_inertia=a("chaser.inertia"),
        base_force_max=a("chaser.f_max"),
        base_torque_max=a("chaser.torque_max"),
        link_radius=a("arm.link_radius"),
        fov=jnp.deg2rad(a("chaser.fov_deg")),
        t_max=_a(g.t_max),
        dt_int=_a(s.planner.dt_int),
        window=_a(c.window),
        fixed_tf=jnp.asarray(bool(c.fixed)),
        face_grasp=jnp.asarray(g.station_mode == "facing"),
        weights=Weights(*(a(f"planner.weights.{f.name}") for f in dataclasses.fields(w))),
        ik_damping=a("planner.ik_damping"),
        standoff=a("planner.standoff"),
        w_min=a("planner.w_min"),
        limit_margin=a("planner.limit_margin"),
        tol_position=a("capture.tol_position"),
        tol_attitude=jnp.deg2rad(a("capture.tol_attitude_deg")),
        tol_velocity=a("capture.tol_velocity"),
        tol_rate=jnp.deg2rad(a("capture.tol_rate_deg_s")),
        jerk_window=jerk_window(a("arm.qdd_max"), a("arm.qddd_max")),
    )


def jerk_window(qdd_max, qddd_max):
    """τ of the jerk-limited profiles, s: max_i 2 θ̈_MAX,i / θ⃛_MAX,i (the
    moving average's jerk is at most 2·max|θ̈|/τ), over the joints with a
    jerk limit; 0 where none has one."""
    on = qddd_max > 0
    return jnp.max(jnp.where(on, 2.0 * qdd_max / jnp.where(on, qddd_max, 1.0), 0.0))


def plan_static(s: Scenario):
    """The static (compiled) structure of a scenario's planner."""
    from .planner import PlanStatic

    g, pl, c = s.guidance, s.planner, s.capture
    m = whole_multiple(pl.dt_int, g.dt)
    if m is None:
        raise ValueError(f"planner.dt_int = {pl.dt_int} is not a whole multiple of guidance.dt = {g.dt}")
    horizon = g.t_max + pl.n_int * pl.dt_int + c.window[1] + g.dt_lqr
    return PlanStatic(
        grid=make_grid(g.dt, g.dt_lqr, horizon, g.gain_nodes),
        n_samples=int(pl.n_samples),
        n_int=int(pl.n_int),
        max_steps_int=m,
        n_window=round((c.window[1] - c.window[0]) / g.dt) + 1,
        ik_iters=int(pl.ik_iters),
        sampling=pl.sampling,
        cloud_f32=pl.cloud_precision == "float32",
        dynamics=bool(pl.dynamics_checks),
        jerk=bool(np.any(np.asarray(s.arm.qddd_max) > 0)),
        free_floating=s.chaser.mode == "free-floating",
    )


def plan_inputs(s: Scenario):
    """``(PlanParams, PlanStatic)`` of a scenario for ``planner.plan``."""
    return plan_params(s, scenario_values(s)), plan_static(s)
