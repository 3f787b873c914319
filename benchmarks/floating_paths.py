"""How much a free-floating base turns along a joint path (issue 23): the
base's rotation is a path integral, ω_b = C(θ) θ̇ with C = −(H_b⁻¹ H_bm)
(its angular rows, the momentum ~0 at t_start), so it depends on the path
in joint space, not on its timing. For each scenario of a campaign
(planned free-flying): the peak rotation along

- the straight joint path from θ(t_start) to the capture configuration;
- the planned path (``planner.joint_state``);
- a reaction-null-space motion toward the capture configuration (θ̇ in the
  null space of C, so no base rotation by construction, with a feedback
  that returns the base to its start): how close it gets.

The rotation is composed step by step (2,000 steps a path, midpoint C).

    python benchmarks/floating_paths.py campaigns/envisat.yaml --n 40 \\
        --json benchmarks/floating-paths-envisat-cpu2.json
"""

from __future__ import annotations

import argparse
import json

import jaxplan

jaxplan.enable_x64()

import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402
from free_floating_drift import _pct  # noqa: E402

from jaxplan import attitude, dynamics, planner  # noqa: E402
from jaxplan.campaign import load_campaign  # noqa: E402
from jaxplan.program import run_scenarios  # noqa: E402
from jaxplan.scenario import make_arm  # noqa: E402

STEPS = 2000


def coupling(arm, m, inertia):
    def C(q):
        Hb, Hbm = dynamics.momentum_matrices(arm, m, inertia, q)
        return -jnp.linalg.solve(Hb, Hbm)[3:]

    return C


def _angle(A):
    return jnp.arctan2(
        0.5 * jnp.linalg.norm(jnp.stack([A[2, 1] - A[1, 2], A[0, 2] - A[2, 0], A[1, 0] - A[0, 1]])),
        0.5 * (jnp.trace(A) - 1.0),
    )


def path_rotation(C, qs, peak=True):
    """Peak base rotation (rad) along the polyline qs (K, N) (``peak``
    False: the rotation after every step, (K − 1,))."""

    def step(A, k):
        dq, qm = qs[k + 1] - qs[k], 0.5 * (qs[k + 1] + qs[k])
        A = A @ attitude.dcm(attitude.rotation_quat(C(qm) @ dq)).T
        return A, _angle(A)

    _, ang = jax.lax.scan(step, jnp.eye(3, dtype=qs.dtype), jnp.arange(qs.shape[0] - 1))
    return jnp.max(ang) if peak else ang


def null_space_motion(C, q0, qf, h=0.01, gain=2.0):
    """θ̇ = P_N (θ_f − θ) (normalised, at most 1) + C⁺(−gain φ): the peak base
    rotation and the closest approach to θ_f over STEPS·2 steps of h."""

    def step(c, _):
        q, A = c
        Cq = C(q)
        ang = _angle(A)
        v = jnp.stack([A[2, 1] - A[1, 2], A[0, 2] - A[2, 0], A[1, 0] - A[0, 1]])
        phi = v * ang / jnp.maximum(2 * jnp.sin(ang), 1e-12)
        Cp = jnp.linalg.pinv(Cq)
        e = qf - q
        g = (jnp.eye(q.shape[0]) - Cp @ Cq) @ e
        g = g / jnp.maximum(jnp.linalg.norm(g), 1e-9) * jnp.minimum(jnp.linalg.norm(e), 1.0)
        dq = h * (g - gain * Cp @ phi)
        A = A @ attitude.dcm(attitude.rotation_quat(Cq @ dq)).T
        return (q + dq, A), (ang, jnp.linalg.norm(qf - q - dq))

    _, (ang, err) = jax.lax.scan(step, (q0, jnp.eye(3, dtype=q0.dtype)), None, length=2 * STEPS)
    return jnp.max(ang), jnp.min(err)


def planned(path: str, n: int):
    """Rows 0..n−1 of a campaign planned (``run_scenarios``) and the
    coupling C of its arm on its base."""
    camp = load_campaign(path)
    out, _ = run_scenarios(camp, 0, np.arange(n))
    s = camp.scenario
    return out, coupling(make_arm(s), s.chaser.mass, jnp.asarray(s.chaser.inertia))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("campaign")
    ap.add_argument("--n", type=int, default=40)
    ap.add_argument("--json")
    a = ap.parse_args()
    out, C = planned(a.campaign, a.n)
    q0, qf = jnp.asarray(out["q_way"][:, 0]), jnp.asarray(out["q_way"][:, -1])
    lam = jnp.linspace(0.0, 1.0, STEPS + 1)[None, :, None]
    straight = jax.jit(jax.vmap(lambda qs: path_rotation(C, qs)))(q0[:, None] + lam * (qf - q0)[:, None])
    rows = {k: jnp.asarray(out[k]) for k in ("t_way", "q_way", "qd_way", "qd_cap", "jerk_window")}

    def along_plan(row):
        t = jnp.linspace(row["t_way"][0], row["t_way"][-1], STEPS + 1)
        return path_rotation(C, planner.joint_state(row, t)[0])

    plan_rot = jax.jit(jax.vmap(along_plan))(rows)
    rns_rot, rns_gap = jax.jit(jax.vmap(lambda a, b: null_space_motion(C, a, b)))(q0, qf)
    res = {
        "campaign": a.campaign,
        "n": a.n,
        "joint_travel_rad": _pct(np.linalg.norm(np.asarray(qf - q0), axis=1)),
        "straight_path_peak_rotation_deg": _pct(np.rad2deg(straight)),
        "planned_path_peak_rotation_deg": _pct(np.rad2deg(plan_rot)),
        "null_space_motion_peak_rotation_deg": _pct(np.rad2deg(rns_rot)),
        "null_space_motion_closest_rad": _pct(rns_gap),
    }
    print(json.dumps(res, indent=1))
    if a.json:
        with open(a.json, "w") as f:
            json.dump(res, f, indent=1)


if __name__ == "__main__":
    main()
