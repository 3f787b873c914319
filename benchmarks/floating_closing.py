"""The free-floating plan's closing, paired (issue 23): the planner's own
free-floating mode (``chaser.mode: free-floating``) on the same scenarios
with the closing as it is and with ``--newton N`` Newton steps a closing
pass (``planner.FF_NEWTON``: the capture configuration solved for the base
floated along the last segment to it, ``planner.floated_newton``). Success
with its Wilson interval, the failure-mode table, McNemar on the discordant
rows, the base's peak drift, and each run's seconds (compilation included,
one run each: a cost, not a speed figure).

    python benchmarks/floating_closing.py campaigns/envisat-free-floating-heavy.yaml --newton 3 \\
        --json benchmarks/floating-closing-heavy-envisat-cpu2.json
"""

from __future__ import annotations

import argparse
import json
import time

import jaxplan

jaxplan.enable_x64()

import jax  # noqa: E402
import numpy as np  # noqa: E402
from dynamics import _pct, _print, summary  # noqa: E402
from floating import FIGURES, variants  # noqa: E402

from jaxplan import planner, program  # noqa: E402
from jaxplan.config import read_yaml  # noqa: E402
from jaxplan.program import run_scenarios  # noqa: E402
from jaxplan.stats import mcnemar_p  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("campaign")
    ap.add_argument("--n", type=int, help="scenarios (default: the campaign's)")
    ap.add_argument("--set", action="append", default=[], help="KEY=VALUE (YAML value)")
    ap.add_argument("--newton", type=int, default=3)
    ap.add_argument("--json")
    a = ap.parse_args()
    # Neither setting may load the other's program from a cache directory: the
    # program cache's key does not hold FF_NEWTON's value.
    jax.config.update("jax_compilation_cache_dir", None)
    camp = variants(read_yaml(a.campaign), a.set)["free-floating"]
    n = camp.scenarios if a.n is None else a.n
    settings = {
        "closing": planner.FF_NEWTON,
        "newton": a.newton,
    }
    res, outs = {"campaign": a.campaign, "set": a.set, "n": n, "settings": {}}, {}
    for name, newton in settings.items():
        # Read by planner.closed when it is traced: a program of its own each.
        planner.FF_NEWTON = newton
        program._COMPILED.clear()
        t = time.perf_counter()
        outs[name], _ = run_scenarios(camp, 0, np.arange(n))
        res["settings"][name] = {"FF_NEWTON": newton}
        res[name] = summary(outs[name])
        res[name]["seconds_with_compilation"] = time.perf_counter() - t
        ok = outs[name]["success"].astype(bool)
        for k in FIGURES:  # floating.py's: the successes' joint rate and acceleration peaks too
            res[name]["peaks"][k] = _pct(outs[name][k])
            res[name]["peaks"][k + "_successes"] = _pct(outs[name][k][ok])
        _print(name, res[name])
    s1, s0 = (outs[k]["success"].astype(bool) for k in ("newton", "closing"))
    b, c = int(np.sum(s1 & ~s0)), int(np.sum(~s1 & s0))
    res["mcnemar"] = {"newton_only": b, "closing_only": c, "p": mcnemar_p(b, c)}
    print(f"McNemar: captured only with Newton {b}, only without {c}, p = {res['mcnemar']['p']:.3g}")
    if a.json:
        with open(a.json, "w") as f:
            json.dump(res, f, indent=1)


if __name__ == "__main__":
    main()
