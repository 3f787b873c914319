"""Issue 23's jerk-limit figures: a campaign planned with its joint jerk
limit (``arm.qddd_max``, the jerk-limited profiles) and without it (the
bang-bang profiles), row by row on the same scenarios: success with its
Wilson interval, the failure-mode table, McNemar, the capture time, and
what the joints' torques do (the base held still, ``dynamics.
inverse_dynamics`` on the executed trajectory, ``planner.joint_state``):

- ``torque_jump_frac``: the largest jump of any joint's torque across a
  switching instant of the planned profiles (both sides, 1e-9 Δt_int apart),
  over τ_MAX: the step a controller is asked to follow;
- ``torque_change_frac``: the largest change of any joint's torque over
  ``--window`` s (default 0.1 s, a 10 Hz joint servo's sample) on a grid
  of that spacing, over τ_MAX;
- ``peak_tau_frac``: the peak |τ_i| / τ_MAX,i on that grid and at the
  switching instants;
- ``jerk_frac``: the largest |Δ³θ/h³| / θ⃛_MAX by finite differences of θ
  alone (jerk-limited rows only).

``--speed R`` times both programs on R scenarios (alternating, median of 3).

    python benchmarks/jerk.py campaigns/envisat-jerk.yaml --json benchmarks/jerk-envisat-cpu2.json
    python benchmarks/jerk.py campaigns/fast-tumble.yaml --qddd-max 0.1 \
        --json benchmarks/jerk-fast-tumble-cpu2.json
"""

from __future__ import annotations

import argparse
import copy

import jaxplan

jaxplan.enable_x64()

import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402
from dynamics import _pct, _print, finish, summary  # noqa: E402

from jaxplan import dynamics, planner  # noqa: E402
from jaxplan.campaign import campaign_from_dict  # noqa: E402
from jaxplan.config import read_yaml  # noqa: E402
from jaxplan.planner.checks import SWITCH_EPS  # noqa: E402
from jaxplan.program import run_scenarios  # noqa: E402
from jaxplan.scenario import make_arm  # noqa: E402
from jaxplan.stats import mcnemar_p  # noqa: E402

KEYS = ("t_way", "q_way", "qd_way", "qd_cap", "jerk_window")


def variants(data: dict, jerk: float | None = None) -> dict:
    """The campaign as written (with its jerk limit; or ``jerk`` on every
    joint of its arm) and without it."""
    d = copy.deepcopy(data)
    if jerk is not None:
        sc = d.setdefault("scenario", {}) or {}
        d["scenario"] = sc
        arm = sc.setdefault("arm", {}) or {}
        sc["arm"] = arm
        n = len(campaign_from_dict(d).scenario.arm.dh)
        arm["qddd_max"] = [jerk] * n
    arm = d["scenario"]["arm"]
    off = copy.deepcopy(d)
    off["scenario"]["arm"] = {**arm, "qddd_max": [0.0] * len(arm["qddd_max"])}
    return {"bang-bang": campaign_from_dict(off), "jerk-limited": campaign_from_dict(d)}


def torque_figures(camp, out: dict, window: float) -> dict:
    """Per scenario: torque_jump_frac, torque_change_frac, peak_tau_frac, jerk_frac."""
    arm = make_arm(camp.scenario)
    qddd = np.asarray(camp.scenario.arm.qddd_max)

    def one(row):
        t_way = row["t_way"]
        T = t_way[1] - t_way[0]
        tau_w = row["jerk_window"]
        seg = planner.trajectory_segments(row["q_way"], row["qd_way"], T, row["qd_cap"], tau_w)
        T_seg = jnp.full((seg.t1.shape[0], 1), T).at[-1].add(-tau_w)
        sw = (jnp.concatenate([seg.t1, T_seg - seg.t3], axis=1) + t_way[:-1, None]).reshape(-1)
        e = SWITCH_EPS * T
        inside = (sw > t_way[0] + e) & (sw < t_way[-1] - e)

        def tau_at(t):
            q, qd, qdd = planner.joint_state(row, t)
            return jax.vmap(lambda a, b, c: dynamics.inverse_dynamics(arm, a, b, c)[0])(q, qd, qdd)

        lo, hi = tau_at(sw - e), tau_at(sw + e)
        jump = jnp.max(jnp.where(inside[:, None], jnp.abs(hi - lo), 0.0) / arm.tau_max)
        n = int(round(float(out["t_way"][0, -1] - out["t_way"][0, 0]) / window))
        grid = t_way[0] + (t_way[-1] - t_way[0]) * jnp.arange(n + 1) / n
        tg = tau_at(grid)
        change = jnp.max(jnp.abs(jnp.diff(tg, axis=0)) / arm.tau_max)
        peak = jnp.maximum(
            jnp.max(jnp.abs(tg) / arm.tau_max), jnp.max(jnp.abs(jnp.concatenate([lo, hi])) / arm.tau_max)
        )
        h = 1e-2
        fine = t_way[0] + h * jnp.arange(int(round(float(out["t_way"][0, -1] - out["t_way"][0, 0]) / h)) + 1)
        q = planner.joint_state(row, fine)[0]
        d3 = jnp.diff(q, n=3, axis=0) / h**3
        jerk = jnp.max(jnp.abs(d3) / jnp.where(qddd > 0, qddd, jnp.inf))
        return jump, change, peak, jerk

    rows = {k: jnp.asarray(out[k]) for k in KEYS}
    res = jax.jit(jax.vmap(one))(rows)
    names = ("torque_jump_frac", "torque_change_frac", "peak_tau_frac", "jerk_frac")
    return {k: np.asarray(v) for k, v in zip(names, res, strict=True)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("campaign")
    ap.add_argument("--n", type=int, help="scenarios (default: the campaign's; 0: none, only --speed)")
    ap.add_argument("--qddd-max", type=float, help="the jerk limit on every joint (default: the campaign's)")
    ap.add_argument("--window", type=float, default=0.1, help="torque change over this many s")
    ap.add_argument("--speed", type=int, default=0, help="time both programs on this many scenarios")
    ap.add_argument("--json")
    a = ap.parse_args()
    camps = variants(read_yaml(a.campaign), a.qddd_max)
    n = camps["jerk-limited"].scenarios if a.n is None else a.n
    res, outs = {"campaign": a.campaign, "torque_window_s": a.window}, {}
    if n:
        for name, c in camps.items():
            outs[name], _ = run_scenarios(c, 0, np.arange(n))
            res[name] = summary(outs[name])
            res[name]["jerk_window_s"] = float(outs[name]["jerk_window"][0])
            figs = torque_figures(c, outs[name], a.window)
            ok = outs[name]["success"].astype(bool)
            for k, v in figs.items():
                if name == "bang-bang" and k == "jerk_frac":
                    continue
                res[name]["peaks"][k] = _pct(v)
                res[name]["peaks"][k + "_successes"] = _pct(v[ok])
            _print(name, res[name])
            t = res[name]["t_capture_s"]
            print(
                f"   t_capture (successes): p50 {t['p50']:.1f} s, p95 {t['p95']:.1f} s, max {t['max']:.1f} s"
            )
        s1, s0 = (outs[k]["success"].astype(bool) for k in ("jerk-limited", "bang-bang"))
        b, c_ = int(np.sum(s1 & ~s0)), int(np.sum(~s1 & s0))
        res["mcnemar"] = {"jerk_only": b, "bang_bang_only": c_, "p": mcnemar_p(b, c_)}
        both = s1 & s0
        dt = outs["jerk-limited"]["t_capture"][both] - outs["bang-bang"]["t_capture"][both]
        res["t_capture_change_s"] = _pct(dt) | {
            "mean": float(dt.mean()) if dt.size else float("nan"),
            "rows_changed": int(np.sum(dt != 0)),
        }
        mean, moved = res["t_capture_change_s"]["mean"], res["t_capture_change_s"]["rows_changed"]
        print(f"McNemar: captured only jerk-limited {b}, only bang-bang {c_}, p = {res['mcnemar']['p']:.3g}")
        print(
            f"t_capture on the {int(both.sum())} captured by both: mean change {mean:+.2f} s, {moved} moved"
        )
    finish(res, camps, a)


if __name__ == "__main__":
    main()
