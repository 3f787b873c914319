"""A tuned scenario file against the settings it replaced, on campaigns
(issue 13): paired, on the same rows, with the independent check.

For each campaign file: rows 0 .. n-1 are planned twice in the same compiled
program, once with the campaign's settings and once with the tuned file's
values of the keys it tunes (``program.run_scenarios(..., values=)``). It
prints success before and after with 95% Wilson intervals, the scenarios
gained and lost, McNemar's exact p, the failure modes, and for the
successes after tuning the finite-difference check of
``benchmarks/feasibility.py`` (rates and accelerations from θ alone).

    python benchmarks/tune_check.py results/tuned-ns16.yaml \
        campaigns/envisat-ns16.yaml campaigns/envisat.yaml --n 2000 --json out.json

``--n-samples`` runs every campaign at that N_S instead of its own (the
tuned file's own n_samples is not applied: only the tuned keys are).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import re
import sys
import time
from pathlib import Path

import jaxplan
from jaxplan._stderr import install

install()  # XLA's two spurious cache-load lines per program, as the CLI (jaxplan/_stderr.py)
jaxplan.enable_x64()
jaxplan.use_all_cores()
jaxplan.enable_compile_cache()

import numpy as np  # noqa: E402
import yaml  # noqa: E402

sys.path.insert(0, str(Path(__file__).parent))
from feasibility import fd_check  # noqa: E402

from jaxplan import planner  # noqa: E402
from jaxplan.campaign import load_campaign  # noqa: E402
from jaxplan.program import run_scenarios  # noqa: E402
from jaxplan.scenario import make_arm, set_value  # noqa: E402
from jaxplan.stats import mcnemar_p, wilson  # noqa: E402


def tuned_values(path) -> dict:
    """The tuned keys and values: those in the file's '# key before after' header."""
    text = Path(path).read_text()
    rows = re.findall(r"^#\s+(\S+\.\S+)\s+([-+0-9.eE]+)\s+([-+0-9.eE]+)\s*$", text, re.M)
    data = yaml.safe_load(text)

    def get(d, key):
        for part in key.split("."):
            d = d[part]
        return float(d)

    return {k: get(data, k) for k, _, _ in rows}


def check(path, values: dict, n: int, n_samples: int | None) -> dict:
    camp = dataclasses.replace(load_campaign(path), scenarios=n)
    if n_samples is not None:
        camp = dataclasses.replace(camp, scenario=set_value(camp.scenario, "planner.n_samples", n_samples))
    s = camp.grid()[0].scenario
    ids = np.arange(n)
    t0 = time.perf_counter()
    a, _ = run_scenarios(camp, 0, ids)
    b, _ = run_scenarios(camp, 0, ids, values)
    wall = time.perf_counter() - t0
    sa, sb = a["success"].astype(bool), b["success"].astype(bool)

    def modes(o):
        return {k: int(np.sum((o["failures"] & bit) != 0)) for k, (bit, _) in planner.FAILURE_MODES.items()}

    gained, lost = int(np.sum(~sa & sb)), int(np.sum(sa & ~sb))
    return {
        "campaign": path,
        "seed": camp.seed,
        "n_samples": s.planner.n_samples,
        "n": n,
        "before": int(sa.sum()),
        "after": int(sb.sum()),
        "before_wilson_95": list(wilson(int(sa.sum()), n)),
        "after_wilson_95": list(wilson(int(sb.sum()), n)),
        "gained": gained,
        "lost": lost,
        "mcnemar_p": mcnemar_p(lost, gained),
        "failures_before": modes(a),
        "failures_after": modes(b),
        "claimed_peak_qd_frac_success_after": float(np.max(b["peak_qd_frac"][sb])) if sb.any() else None,
        "claimed_peak_qdd_frac_success_after": float(np.max(b["peak_qdd_frac"][sb])) if sb.any() else None,
        "independent_check_success_after": fd_check(b, np.flatnonzero(sb), make_arm(s)),
        "wall_s_incl_compile": wall,
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("tuned", help="TUNED.yaml written by jaxplan tune")
    ap.add_argument("campaigns", nargs="+")
    ap.add_argument("--n", type=int, default=1000, help="rows per campaign (default 1000)")
    ap.add_argument("--n-samples", type=int, default=None, help="run every campaign at this N_S")
    ap.add_argument("--json", default=None)
    a = ap.parse_args()
    values = tuned_values(a.tuned)
    print("tuned values: " + ", ".join(f"{k} = {v:.4g}" for k, v in values.items()))
    out = []
    for path in a.campaigns:
        r = check(path, values, a.n, a.n_samples)
        out.append(r)
        n = r["n"]
        (l0, h0), (l1, h1) = r["before_wilson_95"], r["after_wilson_95"]
        fb = ", ".join(f"{k} {v}" for k, v in r["failures_before"].items() if v)
        fa = ", ".join(f"{k} {v}" for k, v in r["failures_after"].items() if v)
        c = r["independent_check_success_after"]
        print(f"\n{path} (seed {r['seed']}, N_S = {r['n_samples']}), rows 0..{n - 1}")
        print(
            f"  before {r['before']}/{n} = {100 * r['before'] / n:.1f}% "
            f"[{100 * l0:.1f}, {100 * h0:.1f}]  {fb}"
        )
        print(
            f"  after  {r['after']}/{n} = {100 * r['after'] / n:.1f}% [{100 * l1:.1f}, {100 * h1:.1f}]  {fa}"
        )
        print(f"  paired: {r['gained']} gained, {r['lost']} lost, McNemar exact p = {r['mcnemar_p']:.3g}")
        if c["n"]:
            print(
                f"  after, planner peak rate/accel max {r['claimed_peak_qd_frac_success_after']:.4f}/"
                f"{r['claimed_peak_qdd_frac_success_after']:.4f}; "
                f"finite differences over {c['n']} successes: "
                f"max rate {c['fd_peak_qd_frac_max']:.4f}, max accel {c['fd_peak_qdd_frac_max']:.4f}, "
                f"violating eqs. (6)-(8): {c['violating']}"
            )
    if a.json:
        with open(a.json, "w") as f:
            json.dump({"tuned": a.tuned, "values": values, "campaigns": out}, f, indent=1)


if __name__ == "__main__":
    main()
