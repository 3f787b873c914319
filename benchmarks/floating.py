"""Issue 23's free-floating figures: a campaign flown with the base
free-floating over the arm phase (``chaser.mode: free-floating``) and
free-flying (the base held, today's default), row by row on the same
scenarios: success with its Wilson interval, the failure-mode table,
McNemar, the free-floating base's peak attitude drift from the LOS
attitude (p50, p95, max), the worst FoV margin and the capture errors.
``--speed R`` times both programs on R scenarios (alternating, median of 3).
``--set KEY=VALUE`` changes a scenario key in both (``chaser.inertia`` and
``chaser.mass`` scaled, to see where free-floating becomes flyable).

    python benchmarks/floating.py campaigns/envisat-free-floating.yaml \\
        --json benchmarks/floating-envisat-cpu2.json
"""

from __future__ import annotations

import argparse
import copy

import jaxplan

jaxplan.enable_x64()

import numpy as np  # noqa: E402
import yaml  # noqa: E402
from dynamics import _pct, _print, finish, summary  # noqa: E402

from jaxplan.campaign import campaign_from_dict  # noqa: E402
from jaxplan.config import read_yaml  # noqa: E402
from jaxplan.program import run_scenarios  # noqa: E402
from jaxplan.stats import mcnemar_p  # noqa: E402

FIGURES = (
    "peak_qd_frac",
    "peak_qdd_frac",
    "peak_base_drift_deg",
    "fov_margin_deg",
    "pos_error",
    "att_error_deg",
    "vel_error",
    "rate_error_deg_s",
)


def variants(data: dict, sets: list[str]) -> dict:
    """The campaign free-flying and free-floating, with the ``--set`` keys."""
    out = {}
    for mode in ("free-flying", "free-floating"):
        d = copy.deepcopy(data)
        sc = d.setdefault("scenario", {}) or {}
        d["scenario"] = sc
        for kv in sets:
            key, value = kv.split("=", 1)
            sec, name = key.split(".", 1)
            sc.setdefault(sec, {})[name] = yaml.safe_load(value)
        sc.setdefault("chaser", {})["mode"] = mode
        out[mode] = campaign_from_dict(d)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("campaign")
    ap.add_argument("--n", type=int, help="scenarios (default: the campaign's; 0: none, only --speed)")
    ap.add_argument("--set", action="append", default=[], help="KEY=VALUE in both variants (YAML value)")
    ap.add_argument("--speed", type=int, default=0, help="time both programs on this many scenarios")
    ap.add_argument("--json")
    a = ap.parse_args()
    camps = variants(read_yaml(a.campaign), a.set)
    n = camps["free-floating"].scenarios if a.n is None else a.n
    res, outs = {"campaign": a.campaign, "set": a.set}, {}
    if n:
        for name, c in camps.items():
            outs[name], _ = run_scenarios(c, 0, np.arange(n))
            res[name] = summary(outs[name])
            ok = outs[name]["success"].astype(bool)
            for k in FIGURES:
                res[name]["peaks"][k] = _pct(outs[name][k])
                res[name]["peaks"][k + "_successes"] = _pct(outs[name][k][ok])
            _print(name, res[name])
        s1, s0 = (outs[k]["success"].astype(bool) for k in ("free-floating", "free-flying"))
        b, c_ = int(np.sum(s1 & ~s0)), int(np.sum(~s1 & s0))
        res["mcnemar"] = {"floating_only": b, "flying_only": c_, "p": mcnemar_p(b, c_)}
        print(
            f"McNemar: captured only free-floating {b}, only free-flying {c_}, p = {res['mcnemar']['p']:.3g}"
        )
    finish(res, camps, a)


if __name__ == "__main__":
    main()
