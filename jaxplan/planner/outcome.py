"""Phase 6, the outcome of one scenario (SPEC §2.5): the capture check of
eqs. (1)–(4) at t_f (``capture_errors``), the failure taxonomy
(``FAILURE_MODES``: name -> (bit, serious?)) and the fixed-shape ``Outcome``
(metrics, failure bitmask, trajectory) that ``assemble`` builds from the
phases' results. A capture succeeds when no serious bit is set.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp

from .. import kinematics, profiles
from ..guidance import GuidanceResult
from ..potential import safe_norm
from .capture import CaptureState
from .checks import Checks
from .horizon import Timeline, base_at, grasp_at
from .ik import orientation_error
from .params import PlanParams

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
    "JOINT_TORQUE": (1 << 11, True),
    "BASE_REACTION": (1 << 12, True),
}


SERIOUS = sum(b for b, s in FAILURE_MODES.values() if s)
MINOR = sum(b for b, s in FAILURE_MODES.values() if not s)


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
    # Arm dynamics (``planner.dynamics_checks``; NaN where off): peak |τ_i|/τ_MAX,i,
    # and the base's hold force and torque per body axis over f_MAX and torque_max.
    peak_tau_frac: jax.Array
    peak_base_force_frac: jax.Array
    peak_base_torque_frac: jax.Array
    # Free-floating (chaser.mode; NaN free-flying): the base's largest attitude
    # drift from the LOS attitude over the arm phase, deg.
    peak_base_drift_deg: jax.Array
    min_keep_out_h: jax.Array
    min_clearance: jax.Array
    fov_margin_deg: jax.Array
    ik_iters: jax.Array
    ik_residual: jax.Array
    saturation_frac: jax.Array
    # Trajectory: the waypoints, and the rate cap of the profiles between
    # them; ``joint_state`` evaluates the exact continuous trajectory.
    # Jerk-limited (jerk_window τ > 0), the waypoints but the first and the
    # last (the capture state) are the primitive's, which the arm averages
    # over τ (``profiles.evaluate_chain``).
    t_way: jax.Array  # (N_int+1,) s
    q_way: jax.Array  # (N_int+1, N) rad
    qd_way: jax.Array  # (N_int+1, N) rad/s
    qd_cap: jax.Array  # (N,) rate cap of the segment profiles (limit_margin·θ̇_MAX), rad/s
    jerk_window: jax.Array  # () τ of the jerk-limited profiles (arm.qddd_max), s; 0: none
    ee_way: jax.Array  # (N_int+1, 3) end-effector position, LVLH, m
    grasp_way: jax.Array  # (N_int+1, 3) grasp point, LVLH, m
    base_way: jax.Array  # (N_int+1, 3) base position, LVLH, m
    base_vel_way: jax.Array  # (N_int+1, 3) base velocity, LVLH, m/s
    station: jax.Array  # (3,) the station the base held, LVLH, m


class CaptureErrors(NamedTuple):
    """Eqs. (1)–(4) at t_f: the end-effector against the grasp frame."""

    pos: jax.Array  # m
    att: jax.Array  # rad
    vel: jax.Array  # m/s
    rate: jax.Array  # rad/s


def capture_errors(p: PlanParams, tl: Timeline, cap: CaptureState) -> CaptureErrors:
    """The capture check, eqs. (1)-(4), re-evaluated from FK at t_f."""
    arm = p.arm
    Tb_f, xb_f = base_at(tl, cap.i_f)
    gr_f = grasp_at(p, tl, cap.i_f)
    T_ee_f = kinematics.forward(arm, Tb_f, cap.q)
    twist_f = kinematics.jacobian(arm, Tb_f, cap.q) @ jnp.concatenate([xb_f, cap.qd])
    return CaptureErrors(
        pos=safe_norm(T_ee_f[:3, 3] - gr_f.T[:3, 3]),
        att=orientation_error(T_ee_f[:3, :3], gr_f.T[:3, :3]),
        vel=safe_norm(twist_f[:3] - gr_f.v),
        rate=safe_norm(twist_f[3:] - gr_f.omega),
    )


def failure_bits(p: PlanParams, gres: GuidanceResult, cap, chk: Checks, err: CaptureErrors, finite):
    """The failure bitmask (int32) of SPEC §2.5."""
    miss = (
        (err.pos > p.tol_position)
        | (err.att > p.tol_attitude)
        | (err.vel > p.tol_velocity)
        | (err.rate > p.tol_rate)
    )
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
        # NaN (checks off) compares false: never set.
        "JOINT_TORQUE": chk.peak_tau_frac > 1.0 + 1e-9,
        "BASE_REACTION": (chk.peak_base_force_frac > 1.0 + 1e-9) | (chk.peak_base_torque_frac > 1.0 + 1e-9),
    }
    failures = jnp.zeros((), jnp.int32)
    for name, flag in bits.items():
        failures = failures | jnp.where(flag, FAILURE_MODES[name][0], 0).astype(jnp.int32)
    return failures


def assemble(
    p: PlanParams,
    tl: Timeline,
    cap: CaptureState,
    chk: Checks,
    idx,
    q_way,
    qd_way,
    qd_cap,
    dynamics=False,
    jerk=False,
) -> Outcome:
    """The ``Outcome`` of one scenario from its phases: the timeline, the
    final capture state, the checks, the guidance rows ``idx`` of the
    waypoints and the joint trajectory (``q_way``, ``qd_way``, ``qd_cap``).
    ``p`` is the plan's parameters (the arm in its branch limits);
    ``dynamics`` (static): whether the checks computed the dynamics peaks;
    ``jerk`` (static): jerk-limited profiles (the end-effector positions
    ``ee_way`` are then those of the executed trajectory at the waypoints' times)."""
    arm, dt = p.arm, p.guidance.dt
    err = capture_errors(p, tl, cap)
    gres, xs, n_total = tl.gres, tl.gres.x, tl.gres.x.shape[0] - 1
    t_way = idx.astype(q_way.dtype) * dt
    q_exec = q_way
    if jerk:
        s = jnp.arange(q_way.shape[0], dtype=q_way.dtype) * tl.dt_int
        q_exec = profiles.evaluate_chain(q_way, qd_way, tl.dt_int, qd_cap, p.jerk_window, s)[0]
        q_exec = q_exec.at[-1].set(q_way[-1])  # the capture state, exactly
    ee_way = jax.vmap(lambda q, i: kinematics.forward(arm, base_at(tl, i)[0], q)[:3, 3])(q_exec, idx)
    grasp_way = jax.vmap(lambda i: grasp_at(p, tl, i).T[:3, 3])(idx)
    if tl.ff_T is not None:  # free-floating: where the base floated to
        base_rows = jax.vmap(lambda i: (lambda T, xb: (T[:3, 3], xb[:3]))(*base_at(tl, i)))(idx)
    metrics = dict(
        delta_v=gres.delta_v,
        t_arrival=gres.t_arrival,
        t_capture=cap.i_f.astype(q_way.dtype) * dt,
        pos_error=err.pos,
        att_error_deg=jnp.rad2deg(err.att),
        vel_error=err.vel,
        rate_error_deg_s=jnp.rad2deg(err.rate),
        min_manipulability=chk.min_manipulability,
        peak_qd_frac=chk.peak_qd_frac,
        peak_qdd_frac=chk.peak_qdd_frac,
        peak_tau_frac=chk.peak_tau_frac,
        peak_base_force_frac=chk.peak_base_force_frac,
        peak_base_torque_frac=chk.peak_base_torque_frac,
        peak_base_drift_deg=jnp.rad2deg(chk.peak_base_drift),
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
        jerk_window=p.jerk_window,
        ee_way=ee_way,
        grasp_way=grasp_way,
        base_way=xs[jnp.clip(idx, 0, n_total), :3] if tl.ff_T is None else base_rows[0],
        base_vel_way=xs[jnp.clip(idx, 0, n_total), 3:] if tl.ff_T is None else base_rows[1],
        station=tl.station,
    )
    finite = jnp.all(jnp.array([jnp.all(jnp.isfinite(v)) for v in traj.values()]))
    # t_arrival is inf when never arrived; the dynamics peaks and the drift are
    # NaN when not computed (free-floating: no base force and torque).
    unchecked = {"t_arrival"} | (
        {"peak_tau_frac", "peak_base_force_frac", "peak_base_torque_frac"} if not dynamics else set()
    )
    unchecked |= (
        {"peak_base_drift_deg"} if tl.ff_T is None else {"peak_base_force_frac", "peak_base_torque_frac"}
    )
    finite = finite & jnp.all(jnp.isfinite(jnp.array([metrics[k] for k in metrics if k not in unchecked])))
    failures = failure_bits(p, gres, cap, chk, err, finite)
    success = (failures & SERIOUS) == 0
    return Outcome(success=success, failures=failures, **metrics, **traj)
