"""Figures of one planned capture (matplotlib, Agg backend)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from . import kinematics, planner  # noqa: E402
from .scenario import make_arm  # noqa: E402

__all__ = ["plot_capture"]


def _fine_joints(o, substeps=20):
    """Times, joint angles and rates along the Hermite segments."""
    t = np.asarray(o.t_way)
    T = float(t[1] - t[0])
    q, qd = planner.sample_segments(jnp.asarray(o.q_way), jnp.asarray(o.qd_way), T, substeps)
    s = np.arange(substeps) / substeps
    tt = np.concatenate([(t[:-1, None] + T * s[None, :]).reshape(-1), t[-1:]])
    return tt, np.asarray(q), np.asarray(qd)


def plot_capture(o, scn, gres, outdir) -> list[Path]:
    """Write the figures of one scenario to ``outdir``; return their paths.

    ``o``: a ``planner.Outcome``; ``scn``: its ``Scenario``; ``gres``: the
    guidance result (for the base path).
    """
    out = Path(outdir)
    out.mkdir(parents=True, exist_ok=True)
    paths = []

    # 1. End-effector and grasp-point paths in LVLH (seed Figure 1).
    fig = plt.figure(figsize=(7, 6))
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
    paths.append(out / "ee_path.png")
    fig.savefig(paths[-1], dpi=110, bbox_inches="tight")
    plt.close(fig)

    # 2. Base path with the keep-out zone (two projections).
    x = np.asarray(gres.x)[: int(gres.i_arrival) + 1]
    c = np.asarray(scn.target.keep_out)
    th = np.linspace(0, 2 * np.pi, 200)
    fig, axs = plt.subplots(1, 2, figsize=(11, 5))
    for ax, (i, j), name in zip(axs, [(1, 0), (1, 2)], ["x radial [m]", "z orbit normal [m]"], strict=True):
        ax.plot(x[:, i], x[:, j], label="base CoM path")
        ax.plot(c[i] * np.cos(th), c[j] * np.sin(th), "r-", label="keep-out zone")
        ax.plot(*np.asarray(scn.guidance.station)[[i, j]], "k*", ms=10, label="station")
        ax.plot(x[0, i], x[0, j], "go", label="start")
        ax.set_xlabel("y along-track [m]")
        ax.set_ylabel(name)
        ax.set_aspect("equal", adjustable="datalim")
        ax.grid(alpha=0.3)
    axs[0].legend(fontsize=8)
    fig.suptitle(
        f"Adaptive LQR/APF approach: delta-v {float(o.delta_v):.3f} m/s, arrival {float(o.t_arrival):.0f} s"
    )
    paths.append(out / "base_path.png")
    fig.savefig(paths[-1], dpi=110, bbox_inches="tight")
    plt.close(fig)

    # 3. Joint angles and rates against their limits.
    tt, q, qd = _fine_joints(o)
    n = q.shape[1]
    fig, axs = plt.subplots(2, 1, figsize=(9, 7), sharex=True)
    colors = plt.cm.tab10(np.arange(n))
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
    axs[0].set_title("Joint trajectory (cubic Hermite segments)")
    for ax in axs:
        ax.grid(alpha=0.3)
    paths.append(out / "joints.png")
    fig.savefig(paths[-1], dpi=110, bbox_inches="tight")
    plt.close(fig)

    # 4. Manipulability over time.
    arm = make_arm(scn)
    w = np.asarray(jax.vmap(lambda q: kinematics.manipulability(arm, q))(jnp.asarray(q)))
    fig, ax = plt.subplots(figsize=(8, 4))
    ax.plot(tt, w, label="manipulability")
    ax.axhline(scn.planner.w_min, color="r", ls="--", label="w_min (NEAR_SINGULAR)")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("Yoshikawa manipulability [m^3]")
    ax.set_title("Manipulability along the joint trajectory")
    ax.legend()
    ax.grid(alpha=0.3)
    paths.append(out / "manipulability.png")
    fig.savefig(paths[-1], dpi=110, bbox_inches="tight")
    plt.close(fig)
    return paths
