"""Figures of one planned capture (matplotlib, Agg backend)."""

from __future__ import annotations

from pathlib import Path

import jax
import jax.numpy as jnp
import matplotlib
import numpy as np
from matplotlib.figure import Figure

from . import kinematics, planner
from .scenario import make_arm

__all__ = ["plot_capture", "fig_ee_path", "fig_base_path", "fig_joints", "fig_manipulability"]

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
    axs[0].set_title("Joint trajectory (minimum-acceleration segments, planner.joint_state)")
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


def plot_capture(o, scn, gres, outdir) -> list[Path]:
    """Write the figures of one scenario to ``outdir``; return their paths.

    ``o``: a ``planner.Outcome``; ``scn``: its ``Scenario``; ``gres``: the
    guidance result (for the base path).
    """
    out = Path(outdir)
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    for name, fig in (
        ("ee_path.png", fig_ee_path(o)),
        ("base_path.png", fig_base_path(o, scn, gres)),
        ("joints.png", fig_joints(o, scn)),
        ("manipulability.png", fig_manipulability(o, scn)),
    ):
        paths.append(out / name)
        fig.savefig(paths[-1], dpi=110, bbox_inches="tight")
    return paths
