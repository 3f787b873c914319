"""An independent check of the free-floating captures (issue 23): for each
claimed capture of a free-floating campaign, the base floated along the
flown joint trajectory by Pinocchio's forward dynamics of the
free-floating system (CRBA and nonlinear effects, the joints' θ̈
prescribed, no force and no torque on the base) integrated by scipy's
DOP853 at 1e-12 (``tests/test_dynamics_checks.floated_by_pinocchio``, not
``dynamics.free_floating``), from the state guidance leaves the base in at
t_start; the end-effector at t_f on that base by the NumPy forward
kinematics of ``numpy_ref`` (not ``kinematics.forward``); the grasp point
at t_f from the target's initial state propagated by scipy
(``truth_check.true_grasp_lvlh``, not ``attitude.propagate``). A claimed
capture whose miss exceeds ``capture.tol_position`` is a false success.

    python benchmarks/floating_check.py campaigns/envisat-free-floating-heavy.yaml --n 1000 --check 40 \\
        --json benchmarks/floating-check-heavy-cpu2.json
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import jaxplan

jaxplan.enable_x64()

import numpy as np  # noqa: E402
import numpy_ref  # noqa: E402
import truth_check  # noqa: E402

from jaxplan.campaign import load_campaign  # noqa: E402
from jaxplan.program import run_scenarios  # noqa: E402
from jaxplan.scenario import plan_inputs  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
import pinocchio as pin  # noqa: E402
from test_dynamics_checks import floated_by_pinocchio  # noqa: E402


class _Row:
    """One scenario's outcome fields as ``_scipy_free_floating`` reads them."""

    def __init__(self, out: dict, i: int):
        for k in ("t_way", "q_way", "qd_way", "qd_cap", "base_way", "base_vel_way"):
            setattr(self, k, out[k][i])


def independent_miss(p, arm_np, truth: dict, o) -> tuple[float, float]:
    """(miss m, base turn deg) of one flown free-floating trajectory ``o``
    (``t_way``, ``q_way``, ``qd_way``, ``qd_cap``, ``base_way``,
    ``base_vel_way``): the base floated by Pinocchio and scipy, the
    end-effector at t_f by ``numpy_ref``, the grasp point from the target's
    true initial state (``truth``: ``target.inertia``, ``.q0``, ``.omega0``,
    ``.grasp_position``) propagated by scipy."""
    ref, R0 = floated_by_pinocchio(p, o)
    y = ref[-1]
    R = pin.Quaternion(y[6], y[3], y[4], y[5]).toRotationMatrix()
    Tb = np.block([[R, y[:3, None]], [np.zeros((1, 3)), np.ones((1, 1))]])
    ee = numpy_ref.fk(arm_np, Tb, np.asarray(o.q_way[-1], float)[None])[2][0, :3, 3]
    gr = truth_check.true_grasp_lvlh(
        truth["target.inertia"],
        truth["target.q0"],
        truth["target.omega0"],
        truth["target.grasp_position"],
        float(o.t_way[-1]),
    )
    return float(np.linalg.norm(ee - gr)), float(np.rad2deg(np.linalg.norm(pin.log3(R0.T @ R))))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("campaign")
    ap.add_argument("--n", type=int, default=200, help="scenarios planned")
    ap.add_argument(
        "--check", type=int, default=20, help="claimed captures re-checked (spread over the rows)"
    )
    ap.add_argument("--json")
    a = ap.parse_args()
    camp = load_campaign(a.campaign)
    gp = camp.grid()[0]
    s = gp.scenario
    p, _ = plan_inputs(s)
    arm_np = truth_check.arm_of(s)
    out, par = run_scenarios(camp, 0, np.arange(a.n))
    ok = np.flatnonzero(out["success"].astype(bool))
    pick = ok[np.unique(np.linspace(0, len(ok) - 1, min(a.check, len(ok))).round().astype(int))]
    default = {
        "target.inertia": np.asarray(s.target.inertia, float),
        "target.q0": np.asarray(s.target.q0, float),
        "target.omega0": np.asarray(s.target.omega0, float),
        "target.grasp_position": np.asarray(s.target.grasp_position, float),
    }
    rows, t0 = [], time.time()
    for i in pick:
        o = _Row(out, i)
        truth = {k: np.asarray(par[k][i]) if k in par else v for k, v in default.items()}
        miss, drift = independent_miss(p, arm_np, truth, o)
        rows.append(
            {
                "row": int(i),
                "miss_m": miss,
                "claimed_pos_error_m": float(out["pos_error"][i]),
                "base_turn_deg": drift,
            }
        )
        print(
            f"row {i}: miss {miss:.2e} m (claimed {out['pos_error'][i]:.2e}), base turned {drift:.2f} deg",
            flush=True,
        )
    miss = np.array([r["miss_m"] for r in rows])
    tol = float(s.capture.tol_position)
    res = {
        "campaign": a.campaign,
        "planned": a.n,
        "claimed": int(len(ok)),
        "checked": len(rows),
        "beyond_tolerance": int(np.sum(miss > tol)),
        "miss_m": {"p50": float(np.median(miss)), "max": float(miss.max())} if len(rows) else {},
        "seconds": round(time.time() - t0, 1),
        "rows": rows,
    }
    print(
        f"{res['claimed']} of {a.n} claimed; {len(rows)} re-checked by Pinocchio + scipy: "
        f"{res['beyond_tolerance']} beyond {tol} m (miss p50 {res['miss_m'].get('p50', float('nan')):.2e}, "
        f"max {res['miss_m'].get('max', float('nan')):.2e} m)"
    )
    if a.json:
        with open(a.json, "w") as f:
            json.dump(res, f, indent=1)


if __name__ == "__main__":
    main()
