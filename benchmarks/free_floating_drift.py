"""What today's plans would do with the base let go (issue 23): each plan of a
campaign (built on the free-flying hypothesis, the base holding its pose)
flown with a free-floating base (``dynamics.free_floating``: no force and no
torque on the base over the arm phase, the momentum of t_start kept). Per
scenario: the base's peak attitude drift from the LOS attitude the plan
assumed, its peak position drift, the worst FoV margin along the drift, and
the end-effector's miss of the grasp point at t_f (forward kinematics on the
drifted base). p50, p95, max over the scenarios.

    python benchmarks/free_floating_drift.py campaigns/envisat.yaml --n 200 \\
        --json benchmarks/free-floating-drift-cpu2.json
"""

from __future__ import annotations

import argparse
import json

import jaxplan

jaxplan.enable_x64()

import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

from jaxplan import attitude, dynamics, kinematics, los  # noqa: E402
from jaxplan.campaign import load_campaign  # noqa: E402
from jaxplan.program import run_scenarios  # noqa: E402
from jaxplan.scenario import make_arm  # noqa: E402


def drift(arm, m, inertia, radius, fov, row):
    r0, v0 = row["base_way"][0], row["base_vel_way"][0]
    R0, w0 = los.los_attitude(r0, v0)  # base -> LVLH, LVLH rate
    quat0 = attitude.quat_from_dcm(R0.T)
    twist0 = jnp.concatenate([R0.T @ v0, R0.T @ w0])
    ff = dynamics.free_floating(
        arm, m, inertia, row["t_way"], row["q_way"], row["qd_way"], row["qd_cap"], r0, quat0, twist0
    )
    A = jax.vmap(attitude.dcm)(ff.quat.reshape(-1, 4))  # LVLH -> base, drifted
    r = ff.r.reshape(-1, 3)
    R_los = jax.vmap(los.los_frame)(r)
    ang = jax.vmap(lambda a, b: jnp.arccos(jnp.clip(0.5 * (jnp.trace(a @ b) - 1.0), -1.0, 1.0)))(A, R_los)
    fov_m = jax.vmap(lambda a, r: los.fov_margin(a.T, r, radius, fov))(A, r)
    Tb = jnp.eye(4).at[:3, :3].set(A[-1].T).at[:3, 3].set(r[-1])
    ee = kinematics.forward(arm, Tb, row["q_way"][-1])[:3, 3]
    return (
        jnp.max(ang),
        jnp.max(jnp.linalg.norm(r - r0, axis=1)),
        jnp.min(fov_m),
        jnp.linalg.norm(ee - row["grasp_way"][-1]),
    )


def _pct(x):
    x = np.asarray(x, float)
    return {"p50": float(np.percentile(x, 50)), "p95": float(np.percentile(x, 95)), "max": float(x.max())}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("campaign")
    ap.add_argument("--n", type=int, default=200)
    ap.add_argument("--json")
    a = ap.parse_args()
    camp = load_campaign(a.campaign)
    out, _ = run_scenarios(camp, 0, np.arange(a.n))
    s = camp.scenario
    arm = make_arm(s)
    keys = ("t_way", "q_way", "qd_way", "qd_cap", "base_way", "base_vel_way", "grasp_way")
    rows = {k: jnp.asarray(out[k]) for k in keys}
    f = jax.jit(
        jax.vmap(
            lambda row: drift(
                arm,
                s.chaser.mass,
                jnp.asarray(s.chaser.inertia),
                s.target.radius,
                jnp.deg2rad(s.chaser.fov_deg),
                row,
            )
        )
    )
    ang, pos, fov_m, miss = (np.asarray(x) for x in f(rows))
    ok = out["success"].astype(bool)
    res = {
        "campaign": a.campaign,
        "n": a.n,
        "planned_success": int(ok.sum()),
        "attitude_drift_deg": _pct(np.rad2deg(ang[ok])),
        "position_drift_m": _pct(pos[ok]),
        "worst_fov_margin_deg": _pct(np.rad2deg(fov_m[ok])),
        "fov_lost": int(np.sum(fov_m[ok] < 0)),
        "ee_miss_at_tf_m": _pct(miss[ok]),
        "within_1cm": int(np.sum(miss[ok] < 0.01)),
    }
    print(json.dumps(res, indent=1))
    if a.json:
        with open(a.json, "w") as fh:
            json.dump(res, fh, indent=1)


if __name__ == "__main__":
    main()
