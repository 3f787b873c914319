"""What the planner claims, and what an independent check of its
trajectories finds (issue 12), on whole campaigns.

For each campaign file: every scenario is planned (in memory, through
``program.run_scenarios``, the rows ``jaxplan sweep`` would write), and the
script prints

- the capture success rate with its 95% Wilson interval, and the count of
  every failure mode;
- the planner's own peak joint rate and acceleration as fractions of the
  limits (p50, p95, max), over all scenarios and over the successes;
- the independent check: each success's trajectory is sampled densely with
  ``planner.joint_state`` (64 points per segment), and its rates and
  accelerations are taken by finite differences of θ alone; the largest
  |Δθ/h| / θ̇_MAX and |Δ²θ/h²| / θ̈_MAX over the successes, the joint range
  against [q_min, q_max], and the number of successes that break any of
  eqs. (6)-(8) by more than 1e-6 relative.

    python benchmarks/feasibility.py campaigns/envisat.yaml campaigns/fast-tumble.yaml \
        --json benchmarks/feasibility-cpu2.json

``--seed`` replaces the campaigns' seeds: the same classes on scenarios that
nothing was tuned on.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import time

import jaxplan

jaxplan.enable_x64()

import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

from jaxplan import planner  # noqa: E402
from jaxplan.campaign import load_campaign  # noqa: E402
from jaxplan.program import run_scenarios  # noqa: E402
from jaxplan.scenario import make_arm  # noqa: E402
from jaxplan.stats import wilson  # noqa: E402

PER_SEGMENT = 64  # finite-difference samples per segment

_TRAJ = ("t_way", "q_way", "qd_way", "qd_cap", "jerk_window")


@jax.jit
def _dense(rows):
    """θ at PER_SEGMENT points per segment for a batch of rows."""

    def one(row):
        t = row["t_way"]
        h = (t[1] - t[0]) / PER_SEGMENT
        tt = t[0] + h * jnp.arange((t.shape[0] - 1) * PER_SEGMENT + 1)
        return planner.joint_state(row, tt)[0], h

    return jax.vmap(one)(rows)


def fd_check(out: dict, idx, arm) -> dict:
    """Finite-difference peaks (fractions of the limits) and joint range of
    the scenarios ``idx``; rates and accelerations from θ alone."""
    if len(idx) == 0:
        return {"n": 0}
    qd_max, qdd_max = np.asarray(arm.qd_max), np.asarray(arm.qdd_max)
    q_min, q_max = np.asarray(arm.q_min), np.asarray(arm.q_max)
    vr, ar, lim = [], [], []
    for i0 in range(0, len(idx), 200):
        sel = idx[i0 : i0 + 200]
        rows = {k: jnp.asarray(out[k][sel]) for k in _TRAJ}
        q, h = (np.asarray(x) for x in _dense(rows))
        h = h[:, None, None]
        v = np.diff(q, axis=1) / h
        a = np.diff(q, 2, axis=1) / h**2
        vr.append(np.max(np.abs(v) / qd_max, axis=(1, 2)))
        ar.append(np.max(np.abs(a) / qdd_max, axis=(1, 2)))
        lim.append(np.any((q < q_min - 1e-9) | (q > q_max + 1e-9), axis=(1, 2)))
    vr, ar, lim = np.concatenate(vr), np.concatenate(ar), np.concatenate(lim)
    bad = (vr > 1 + 1e-6) | (ar > 1 + 1e-6) | lim
    return {
        "n": int(len(idx)),
        "fd_peak_qd_frac_max": float(vr.max()),
        "fd_peak_qdd_frac_max": float(ar.max()),
        "fd_peak_qd_frac_p95": float(np.percentile(vr, 95)),
        "fd_peak_qdd_frac_p95": float(np.percentile(ar, 95)),
        "outside_joint_limits": int(lim.sum()),
        "violating": int(bad.sum()),
    }


def _pct(x) -> dict:
    if len(x) == 0:
        return {}
    return {"p50": float(np.median(x)), "p95": float(np.percentile(x, 95)), "max": float(np.max(x))}


def campaign_report(path: str, n: int | None, seed: int | None = None) -> dict:
    camp = load_campaign(path)
    if n is not None:
        camp = dataclasses.replace(camp, scenarios=n)
    if seed is not None:
        camp = dataclasses.replace(camp, seed=seed)
    res = {"campaign": path, "name": camp.name, "seed": camp.seed, "grid": []}
    for gp in camp.grid():
        s = gp.scenario
        arm = make_arm(s)
        t0 = time.perf_counter()
        out, _ = run_scenarios(camp, gp.index, np.arange(camp.scenarios))
        wall = time.perf_counter() - t0
        ok = out["success"].astype(bool)
        fl = out["failures"]
        k, m = int(ok.sum()), len(ok)
        lo, hi = wilson(k, m)
        counts = {name: int(np.sum((fl & bit) != 0)) for name, (bit, _) in planner.FAILURE_MODES.items()}
        res["grid"].append(
            {
                "point": gp.values,
                "n": m,
                "success": k,
                "success_rate": k / m,
                "wilson_95": [lo, hi],
                "failures": counts,
                "claimed_peak_qd_frac_all": _pct(out["peak_qd_frac"]),
                "claimed_peak_qdd_frac_all": _pct(out["peak_qdd_frac"]),
                "claimed_peak_qd_frac_success": _pct(out["peak_qd_frac"][ok]),
                "claimed_peak_qdd_frac_success": _pct(out["peak_qdd_frac"][ok]),
                "independent_check_success": fd_check(out, np.flatnonzero(ok), arm),
                "wall_s_incl_compile": wall,
            }
        )
    return res


def _print(r: dict) -> None:
    for g in r["grid"]:
        lo, hi = g["wilson_95"]
        print(f"\n{r['name']} (seed {r['seed']}) {g['point'] or ''}")
        print(
            f"  success {g['success']}/{g['n']} = {100 * g['success_rate']:.1f}% "
            f"[{100 * lo:.1f}, {100 * hi:.1f}]"
        )
        print("  failure modes: " + ", ".join(f"{k} {v}" for k, v in g["failures"].items() if v))
        for key in ("qd", "qdd"):
            a, s = g[f"claimed_peak_{key}_frac_all"], g[f"claimed_peak_{key}_frac_success"]
            print(
                f"  planner peak {key}/limit: all p50 {a['p50']:.3f} p95 {a['p95']:.3f} max {a['max']:.3f}; "
                f"successes p50 {s.get('p50', float('nan')):.3f} p95 {s.get('p95', float('nan')):.3f} "
                f"max {s.get('max', float('nan')):.3f}"
            )
        c = g["independent_check_success"]
        if c["n"]:
            print(
                f"  finite differences of joint_state over {c['n']} successes: "
                f"max rate {c['fd_peak_qd_frac_max']:.4f}, "
                f"max accel {c['fd_peak_qdd_frac_max']:.4f} of the limits; outside joint limits "
                f"{c['outside_joint_limits']}; violating eqs. (6)-(8): {c['violating']}"
            )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("campaigns", nargs="+")
    ap.add_argument("--n", type=int, default=None, help="scenarios per grid point (default: the campaign's)")
    ap.add_argument(
        "--seed",
        type=int,
        default=None,
        help="campaign seed (default: the file's): held-out scenarios of a class",
    )
    ap.add_argument("--json", default=None)
    a = ap.parse_args()
    reports = []
    for path in a.campaigns:
        r = campaign_report(path, a.n, a.seed)
        _print(r)
        reports.append(r)
    if a.json:
        with open(a.json, "w") as f:
            json.dump(reports, f, indent=1)


if __name__ == "__main__":
    main()
