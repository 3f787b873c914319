"""Issue 23's campaign figures: one campaign planned with the arm's dynamics
unchecked (the seed's free-flying hypothesis, today's default) and checked
(``planner.dynamics_checks``: JOINT_TORQUE, BASE_REACTION), row by row on
the same scenarios: success with its Wilson interval, the failure-mode
table, and the dynamics peaks (p50, p95, max), paired (McNemar).
Also the torque steps of the profiles (the baseline of issue 23's jerk
limit): at every switching instant of every segment, |τ_i(t+) − τ_i(t−)|
over τ_MAX,i, the base held still (``torque_steps``).
``--speed R`` times both programs on R scenarios, alternating, the median
of 3 runs each (compiled beforehand), as scenarios/s.

    python benchmarks/dynamics.py campaigns/envisat.yaml --json benchmarks/dynamics-envisat-cpu2.json
    python benchmarks/dynamics.py campaigns/bench.yaml --n 0 --speed 200 \
        --json benchmarks/dynamics-speed-cpu2.json
"""

from __future__ import annotations

import argparse
import copy
import json

import jaxplan

jaxplan.enable_x64()

import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402
from knowledge import _speed as speed  # noqa: E402

from jaxplan import dynamics, planner  # noqa: E402
from jaxplan.campaign import campaign_from_dict  # noqa: E402
from jaxplan.config import read_yaml  # noqa: E402
from jaxplan.planner.checks import SWITCH_EPS  # noqa: E402
from jaxplan.program import run_scenarios  # noqa: E402
from jaxplan.scenario import make_arm  # noqa: E402
from jaxplan.stats import mcnemar_p, wilson  # noqa: E402

PEAKS = ("peak_tau_frac", "peak_base_force_frac", "peak_base_torque_frac", "peak_qd_frac", "peak_qdd_frac")


def variants(data: dict) -> dict:
    """The campaign as written, with the checks off and on."""
    out = {}
    for name, on in (("unchecked", False), ("checked", True)):
        d = copy.deepcopy(data)
        sc = d.setdefault("scenario", {}) or {}
        d["scenario"] = sc
        sc.setdefault("planner", {})["dynamics_checks"] = on
        out[name] = campaign_from_dict(d)
    return out


def torque_steps(camp, out: dict) -> np.ndarray:
    """Per scenario, the largest jump of any joint's torque at a switching
    instant of the profiles (both sides, 1e-9 Δt_int apart), over τ_MAX."""
    arm = make_arm(camp.scenario)

    def one(t_way, q_way, qd_way, qd_cap):
        T = t_way[1] - t_way[0]
        seg = planner.trajectory_segments(q_way, qd_way, T, qd_cap)
        sw = jnp.concatenate([seg.t1, T - seg.t3], axis=1) + t_way[:-1, None]  # (N_int, 2N)
        e = SWITCH_EPS * T
        row = {"t_way": t_way, "q_way": q_way, "qd_way": qd_way, "qd_cap": qd_cap}
        lo, hi = (planner.joint_state(row, sw.reshape(-1) + s) for s in (-e, e))

        def tau(q, qd, qdd):
            return dynamics.inverse_dynamics(arm, q, qd, qdd)[0]

        step = jnp.abs(jax.vmap(tau)(*hi) - jax.vmap(tau)(*lo)) / arm.tau_max
        inside = (sw.reshape(-1) > t_way[0] + e) & (sw.reshape(-1) < t_way[-1] - e)
        return jnp.max(jnp.where(inside[:, None], step, 0.0))

    keys = ("t_way", "q_way", "qd_way", "qd_cap")
    return np.asarray(jax.jit(jax.vmap(one))(*(jnp.asarray(out[k]) for k in keys)))


def _pct(x) -> dict:
    x = np.asarray(x, float)
    x = x[np.isfinite(x)]
    if not x.size:
        return {}
    return {f"p{q}": float(np.percentile(x, q)) for q in (50, 95)} | {"max": float(x.max())}


def summary(out: dict) -> dict:
    ok = out["success"].astype(bool)
    lo, hi = wilson(int(ok.sum()), len(ok))
    fl = out["failures"].astype(np.int64)
    modes = {k: int(np.sum((fl & b) != 0)) for k, (b, _) in planner.FAILURE_MODES.items()}
    return {
        "n": len(ok),
        "success": int(ok.sum()),
        "rate": float(ok.mean()),
        "ci95": [lo, hi],
        "modes": {k: v for k, v in modes.items() if v},
        "peaks": {k: _pct(out[k]) for k in PEAKS},
        "t_capture_s": _pct(out["t_capture"][ok]) if ok.any() else {},
    }


def _print(name: str, r: dict) -> None:
    print(
        f"{name}: {r['success']}/{r['n']} = {100 * r['rate']:.1f}% "
        f"[{100 * r['ci95'][0]:.1f}, {100 * r['ci95'][1]:.1f}]"
    )
    print("   modes: " + ", ".join(f"{k} {v}" for k, v in r["modes"].items()))
    for k, v in r["peaks"].items():
        if v:
            print(f"   {k}: p50 {v['p50']:.3f}, p95 {v['p95']:.3f}, max {v['max']:.3f}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("campaign")
    ap.add_argument("--n", type=int, help="scenarios (default: the campaign's; 0: none, only --speed)")
    ap.add_argument("--speed", type=int, default=0, help="time both programs on this many scenarios")
    ap.add_argument("--json")
    a = ap.parse_args()
    camps = variants(read_yaml(a.campaign))
    n = camps["checked"].scenarios if a.n is None else a.n
    res, outs = {"campaign": a.campaign}, {}
    if n:
        for name, c in camps.items():
            outs[name], _ = run_scenarios(c, 0, np.arange(n))
            res[name] = summary(outs[name])
            if name == "checked":
                res[name]["peaks"]["torque_step_frac"] = _pct(torque_steps(c, outs[name]))
            _print(name, res[name])
        s1, s0 = outs["checked"]["success"].astype(bool), outs["unchecked"]["success"].astype(bool)
        b, c_ = int(np.sum(s1 & ~s0)), int(np.sum(~s1 & s0))
        res["mcnemar"] = {"checked_only": b, "unchecked_only": c_, "p": mcnemar_p(b, c_)}
        print(
            f"McNemar: captured only when checked {b}, only unchecked {c_}, "
            f"exact p = {res['mcnemar']['p']:.3g}"
        )
    finish(res, camps, a)


def finish(res: dict, camps: dict, a) -> None:
    """``--speed``: both programs timed (knowledge.py's: alternating, median
    of 3); ``--json``: the results written."""
    if a.speed:
        res["speed"] = speed(camps, a.speed)
        for k, v in res["speed"].items():
            print(f"speed {k}: {v['scenarios_per_s']:.2f} scenarios/s (median of {len(v['seconds'])})")
    if a.json:
        with open(a.json, "w") as f:
            json.dump(res, f, indent=1)


if __name__ == "__main__":
    main()
