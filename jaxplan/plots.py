"""Figures of one planned capture (matplotlib, Agg backend)."""

from __future__ import annotations

from pathlib import Path

import jax
import jax.numpy as jnp
import matplotlib
import numpy as np
from matplotlib.figure import Figure

from . import dynamics, kinematics, planner
from .scenario import make_arm

__all__ = ["plot_capture", "fig_ee_path", "fig_base_path", "fig_joints", "fig_manipulability", "fig_torques"]

# Figures are bare ``matplotlib.figure.Figure`` objects (no pyplot state): they
# save from any backend and display inline in Jupyter.


def _fine_joints(o, substeps=20):
    """Times, joint angles and rates of the exact joint trajectory
    (``planner.joint_state``), ``substeps`` points per segment."""
    t = np.asarray(o.t_way)
    tt = np.linspace(t[0], t[-1], (len(t) - 1) * substeps + 1)
    q, qd, _ = planner.joint_state(o, jnp.asarray(tt))
    return tt, np.asarray(q), np.asarray(qd)


def fig_ee_path(o) -> Figure:
    """End-effector and grasp-point paths in LVLH (the seed's Figure 1)."""
    fig = Figure(figsize=(7, 6))
    ax = fig.add_subplot(projection="3d")
    ee, gr = np.asarray(o.ee_way), np.asarray(o.grasp_way)
    ax.plot(*ee.T, "o-", ms=3, label="end-effector (waypoints)")
    ax.plot(*gr.T, "s--", ms=3, label="grasp point")
    ax.scatter(*ee[-1], s=60, c="k", marker="*", label="capture")
    ax.plot(*np.asarray(o.base_way).T, "^:", ms=3, label="chaser base")
    ax.set_xlabel("x radial [m]")
    ax.set_ylabel("y along-track [m]")
    ax.set_zlabel("z orbit normal [m]")
    ax.set_title("End-effector path in LVLH")
    ax.legend(loc="upper left", fontsize=8)
    return fig


def fig_base_path(o, scn, gres) -> Figure:
    """Base path with the keep-out zone, in two LVLH projections."""
    x = np.asarray(gres.x)[: int(gres.i_arrival) + 1]
    c = np.asarray(scn.target.keep_out)
    th = np.linspace(0, 2 * np.pi, 200)
    fig = Figure(figsize=(11, 5))
    axs = fig.subplots(1, 2)
    station = np.asarray(o.station)
    for ax, (i, j), name in zip(axs, [(1, 0), (1, 2)], ["x radial [m]", "z orbit normal [m]"], strict=True):
        ax.plot(x[:, i], x[:, j], label="base CoM path")
        ax.plot(c[i] * np.cos(th), c[j] * np.sin(th), "r-", label="keep-out zone")
        ax.plot(*station[[i, j]], "k*", ms=10, label="station")
        ax.plot(x[0, i], x[0, j], "go", label="start")
        ax.set_xlabel("y along-track [m]")
        ax.set_ylabel(name)
        ax.set_aspect("equal", adjustable="datalim")
        ax.grid(alpha=0.3)
    axs[0].legend(fontsize=8)
    fig.suptitle(
        f"Adaptive LQR/APF approach: delta-v {float(o.delta_v):.3f} m/s, arrival {float(o.t_arrival):.0f} s"
    )
    return fig


def fig_joints(o, scn) -> Figure:
    """Joint angles and rates of the planned trajectory, against the limits."""
    tt, q, qd = _fine_joints(o)
    n = q.shape[1]
    fig = Figure(figsize=(9, 7))
    axs = fig.subplots(2, 1, sharex=True)
    colors = matplotlib.colormaps["tab10"](np.arange(n))
    for k in range(n):
        axs[0].plot(tt, q[:, k], color=colors[k], label=f"joint {k + 1}")
        axs[1].plot(tt, qd[:, k] / scn.arm.qd_max[k], color=colors[k])
    axs[0].axhline(max(scn.arm.q_max), color="k", ls="--", lw=0.8, label="limits")
    axs[0].axhline(min(scn.arm.q_min), color="k", ls="--", lw=0.8)
    axs[1].axhline(1, color="k", ls="--", lw=0.8)
    axs[1].axhline(-1, color="k", ls="--", lw=0.8)
    axs[0].set_ylabel("joint angle [rad]")
    axs[1].set_ylabel("joint rate / rate limit [-]")
    axs[1].set_xlabel("time [s]")
    axs[0].legend(ncol=4, fontsize=8)
    tau = float(getattr(o, "jerk_window", 0.0))
    kind = f"jerk-limited, moving average over {tau:g} s" if tau > 0 else "minimum-acceleration segments"
    axs[0].set_title(f"Joint trajectory ({kind}, planner.joint_state)")
    for ax in axs:
        ax.grid(alpha=0.3)
    return fig


def fig_manipulability(o, scn) -> Figure:
    """Yoshikawa manipulability along the joint trajectory."""
    tt, q, _ = _fine_joints(o)
    arm = make_arm(scn)
    w = np.asarray(jax.vmap(lambda q: kinematics.manipulability(arm, q))(jnp.asarray(q)))
    fig = Figure(figsize=(8, 4))
    ax = fig.subplots()
    ax.plot(tt, w, label="manipulability")
    ax.axhline(scn.planner.w_min, color="r", ls="--", label="w_min (NEAR_SINGULAR)")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("Yoshikawa manipulability [m^3]")
    ax.set_title("Manipulability along the joint trajectory")
    ax.legend()
    ax.grid(alpha=0.3)
    return fig


def dynamics_along(o, scn, gres, substeps=40):
    """Joint torques and the base's hold wrench along the joint trajectory,
    at ``substeps`` points a segment and both sides of every switching
    instant (``planner.checks.dynamics_times``), the base moving as
    guidance flies it (``planner.checks.base_motions``): ``(t, tau (K, N),
    hold (K, 6))``, s, N m, [N; N m] in base axes."""
    from types import SimpleNamespace

    from .planner.checks import base_motions, dynamics_times

    arm = make_arm(scn)
    t_way = jnp.asarray(o.t_way)
    T = t_way[1] - t_way[0]
    tau = float(getattr(o, "jerk_window", 0.0))  # jerk-limited: the primitive's switching instants
    seg = planner.trajectory_segments(
        jnp.asarray(o.q_way), jnp.asarray(o.qd_way), T, jnp.asarray(o.qd_cap), tau if tau > 0 else None
    )
    tt = np.sort(np.asarray((t_way[:-1, None] + dynamics_times(seg, T, substeps)).reshape(-1)))
    q, qd, qdd = planner.joint_state(o, jnp.asarray(tt))
    dt = scn.guidance.dt
    tl = SimpleNamespace(gres=gres)
    m, inertia = jnp.asarray(scn.chaser.mass), jnp.asarray(scn.chaser.inertia)

    i = np.floor(tt / dt + 1e-9).astype(np.int32)
    twists, accels = base_motions(tl, int(i[0]), int(i[-1] - i[0]) + 1, dt)
    loads = jax.vmap(lambda *a: dynamics.loads(arm, m, inertia, *a))
    tau, hold = loads(q, qd, qdd, twists[i - i[0]], accels[i - i[0]])
    return tt, np.asarray(tau), np.asarray(hold)


def fig_torques(o, scn, gres) -> Figure:
    """Joint torques against arm.tau_max, and the force and torque the base's
    actuators need to hold the base (the free-flying hypothesis) against
    chaser.f_max and chaser.torque_max (JOINT_TORQUE, BASE_REACTION)."""
    tt, tau, hold = dynamics_along(o, scn, gres)
    n = tau.shape[1]
    fig = Figure(figsize=(9, 9))
    axs = fig.subplots(3, 1, sharex=True)
    colors = matplotlib.colormaps["tab10"](np.arange(max(n, 3)))
    for k in range(n):
        axs[0].plot(tt, tau[:, k], color=colors[k], lw=1, label=f"joint {k + 1}")
    lim = np.asarray(scn.arm.tau_max)
    axs[0].axhline(lim.max(), color="k", ls="--", lw=0.8, label="tau_max")
    axs[0].axhline(-lim.max(), color="k", ls="--", lw=0.8)
    axs[0].set_ylabel("joint torque [N m]")
    axs[0].legend(ncol=4, fontsize=8)
    for ax, part, limit, what, unit in (
        (axs[1], hold[:, :3], scn.chaser.f_max, "force", "N"),
        (axs[2], hold[:, 3:], scn.chaser.torque_max, "torque", "N m"),
    ):
        for i, name in enumerate("xyz"):
            ax.plot(tt, part[:, i], color=colors[i], lw=1, label=f"base {name}")
        ax.axhline(limit, color="r", ls="--", lw=0.8, label=f"limit ({limit:g} {unit})")
        ax.axhline(-limit, color="r", ls="--", lw=0.8)
        ax.set_ylabel(f"hold {what} [{unit}]")
        ax.legend(ncol=4, fontsize=8)
    axs[2].set_xlabel("time [s]")
    peak = np.max(np.abs(tau) / lim)
    fig.suptitle(
        f"Arm dynamics (free-flying base): peak torque {peak:.2f} x tau_max,\nbase hold "
        f"{np.abs(hold[:, :3]).max() / scn.chaser.f_max:.2f} x f_max, "
        f"{np.abs(hold[:, 3:]).max() / scn.chaser.torque_max:.2f} x torque_max"
    )
    for ax in axs:
        ax.grid(alpha=0.3)
    return fig


def plot_capture(o, scn, gres, outdir) -> list[Path]:
    """Write the figures of one scenario to ``outdir``; return their paths.

    ``o``: a ``planner.Outcome``; ``scn``: its ``Scenario``; ``gres``: the
    guidance result (for the base path).
    """
    out = Path(outdir)
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    figs = [
        ("ee_path.png", fig_ee_path(o)),
        ("base_path.png", fig_base_path(o, scn, gres)),
        ("joints.png", fig_joints(o, scn)),
        ("manipulability.png", fig_manipulability(o, scn)),
    ]
    # The torque figure holds the base on its guided path (free-flying); a
    # free-floating base moves otherwise (its torque peak is in the Outcome).
    if scn.chaser.mode == "free-flying":
        figs.append(("torques.png", fig_torques(o, scn, gres)))
    for name, fig in figs:
        paths.append(out / name)
        fig.savefig(paths[-1], dpi=110, bbox_inches="tight")
    return paths
