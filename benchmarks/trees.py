"""Two versions of the planner timed in one process (issue 24): this tree's
``jaxplan`` and an earlier commit's, imported side by side, each campaign
program compiled once and then timed in alternating rounds on the same
fresh scenarios, with every outcome field of the timed rows compared.

    python benchmarks/trees.py --before 8ceec47 --rounds 7
    python benchmarks/trees.py --before 8ceec47 --campaign campaigns/envisat.yaml --json out.json

The earlier tree is ``git archive <ref> jaxplan``, unpacked in a temporary
directory as the package ``jaxplan_before`` (its modules import each other
relatively, so it runs as it was). Both run on one CPU device (the script
does not call ``jaxplan.use_all_cores``; ``benchmarks/sweep_rate.py`` gives
the user's two-device figure in fresh processes), with the persistent
caches off so neither loads the other's program. This machine's speed
drifts (docs/scaling.md), so the ratio is the median of the per-round
ratios, each round timing both programs back to back.

One process has one set of XLA flags: both trees compile with the ones
this tree's import sets (``_util.prefer_wide_vectors_on_cpu``: 512-bit
vectors on an AVX-512 host), so a change of the flags themselves is
measured by ``benchmarks/sweep_rate.py`` or ``paired.py``, in processes
of their own, not here.
"""

from __future__ import annotations

import argparse
import importlib
import json
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))
from sweep_rate import archive  # noqa: E402


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--before", required=True, help="git ref of the earlier tree")
    ap.add_argument("--campaign", default=str(ROOT / "campaigns" / "bench.yaml"))
    ap.add_argument("--rounds", type=int, default=7)
    ap.add_argument("--batches", type=int, default=2, help="calls of one program per round")
    ap.add_argument("--json", type=Path)
    a = ap.parse_args(argv)

    tmp = tempfile.TemporaryDirectory()
    archive(a.before, Path(tmp.name))
    (Path(tmp.name) / "jaxplan").rename(Path(tmp.name) / "jaxplan_before")
    sys.path.insert(0, tmp.name)

    import jaxplan

    jaxplan.enable_x64()
    import jax
    import numpy as np

    jax.config.update("jax_compilation_cache_dir", None)
    trees = {"before": importlib.import_module("jaxplan_before"), "after": jaxplan}
    progs, camps, first = {}, {}, {}
    for name, pkg in trees.items():
        program = importlib.import_module(f"{pkg.__name__}.program")
        camp = importlib.import_module(f"{pkg.__name__}.campaign").load_campaign(a.campaign)
        W = camp.batch * program._devices()
        t0 = time.perf_counter()
        program.run_scenarios(camp, 0, np.arange(W))
        first[name] = time.perf_counter() - t0
        progs[name], camps[name] = program, camp
        print(f"{name} ({pkg.__file__}): first call {first[name]:.1f} s", flush=True)
    rate = {n: [] for n in trees}
    rows = {n: [] for n in trees}
    nxt = W
    for r in range(a.rounds):
        ids = [np.arange(nxt + W * b, nxt + W * (b + 1)) for b in range(a.batches)]
        nxt += W * a.batches
        for name in ("before", "after") if r % 2 == 0 else ("after", "before"):
            t0 = time.perf_counter()
            outs = [progs[name].run_scenarios(camps[name], 0, i)[0] for i in ids]
            rate[name].append(W * a.batches / (time.perf_counter() - t0))
            rows[name] += outs
        b, f = rate["before"][-1], rate["after"][-1]
        print(f"round {r + 1}: before {b:.1f}, after {f:.1f} scenarios/s", flush=True)
    differ, same_class = set(), 0
    for x, y in zip(rows["before"], rows["after"], strict=True):
        for k in x:
            if not np.array_equal(np.asarray(x[k]), np.asarray(y[k]), equal_nan=True):
                differ.add(k)
        same_class += int(np.sum((x["success"] == y["success"]) & (x["failures"] == y["failures"])))
    n = nxt - W
    res = {
        "campaign": a.campaign,
        "before": a.before,
        "devices": progs["after"]._devices(),
        "rounds": a.rounds,
        "scenarios_per_round_each": W * a.batches,
        "first_call_s": first,
        "scenarios_per_s": rate,
        "median_before": float(np.median(rate["before"])),
        "median_after": float(np.median(rate["after"])),
        "ratio_median_of_rounds": float(np.median(np.asarray(rate["after"]) / np.asarray(rate["before"]))),
        "rows": n,
        "rows_classified_the_same": same_class,
        "success": {k: int(sum(int(o["success"].sum()) for o in rows[k])) for k in rows},
        "fields_that_differ": sorted(differ),
    }
    print(json.dumps({k: v for k, v in res.items() if k != "scenarios_per_s"}, indent=1))
    if a.json:
        a.json.write_text(json.dumps(res, indent=1) + "\n")
    tmp.cleanup()
    return res


if __name__ == "__main__":
    main()
