"""What the orbit's shared gain table buys (issue 24): the campaign program
with ``guidance.GuidanceGrid.shared_gain`` on (one table over ln ρ per batch,
``guidance.shared_table``, read by both guidance passes) against off (one
64-node table over ln d per scenario and pass, ``guidance.gain_table``, and
the first pass's 32 nodes), the same code otherwise. Both programs are
compiled in one process (the persistent caches off, so neither loads the
other) and timed in alternating rounds on fresh scenarios of the campaign,
with ``program.run_scenarios`` on one CPU device (the script does not
call ``jaxplan.use_all_cores``; ``benchmarks/sweep_rate.py`` gives the
user's two-device figure); the rows of the two are compared on the timed
scenarios.

    python benchmarks/shared_gain.py --rounds 7 --json benchmarks/shared-gain-cpu2.json
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--campaign", default=str(ROOT / "campaigns" / "bench.yaml"))
    ap.add_argument("--rounds", type=int, default=7)
    ap.add_argument("--batches", type=int, default=2, help="calls of one program per round")
    ap.add_argument("--json")
    a = ap.parse_args()

    import jaxplan

    jaxplan.enable_x64()
    import jax
    import numpy as np

    from jaxplan import program
    from jaxplan.campaign import load_campaign

    jax.config.update("jax_compilation_cache_dir", None)  # neither variant may load the other's
    camp = load_campaign(a.campaign)
    W = camp.batch * program._devices()
    shared = program.shared_gain
    progs, compile_s = {}, {}
    for on in (False, True):
        program._COMPILED.clear()
        program.shared_gain = lambda st, c, on=on: shared(st, c) if on else st
        t0 = time.perf_counter()
        program.run_scenarios(camp, 0, np.arange(W))
        compile_s[on] = time.perf_counter() - t0
        progs[on] = dict(program._COMPILED)
    times = {False: [], True: []}
    rows = {False: [], True: []}
    nxt = W
    for r in range(a.rounds):
        ids = [np.arange(nxt + W * b, nxt + W * (b + 1)) for b in range(a.batches)]
        nxt += W * a.batches
        for on in (False, True) if r % 2 == 0 else (True, False):
            program._COMPILED.clear()
            program._COMPILED.update(progs[on])
            t0 = time.perf_counter()
            outs = [program.run_scenarios(camp, 0, i)[0] for i in ids]
            times[on].append(W * a.batches / (time.perf_counter() - t0))
            rows[on].append({k: np.concatenate([o[k] for o in outs]) for k in ("success", "failures")})
        t_off, t_on = times[False][-1], times[True][-1]
        print(f"round {r + 1}: per-scenario tables {t_off:.1f}, shared table {t_on:.1f} scenarios/s")
    ratio = float(np.median(np.asarray(times[True]) / np.asarray(times[False])))
    cat = {on: {k: np.concatenate([x[k] for x in rows[on]]) for k in ("success", "failures")} for on in rows}
    on, off = cat[True], cat[False]
    same = int(np.sum((on["success"] == off["success"]) & (on["failures"] == off["failures"])))
    n = len(cat[True]["success"])
    res = {
        "campaign": a.campaign,
        "devices": program._devices(),
        "rounds": a.rounds,
        "scenarios_per_round_each": W * a.batches,
        "first_call_s": {"per_scenario": compile_s[False], "shared": compile_s[True]},
        "scenarios_per_s": {"per_scenario": times[False], "shared": times[True]},
        "median_per_scenario": float(np.median(times[False])),
        "median_shared": float(np.median(times[True])),
        "ratio_median_of_rounds": ratio,
        "rows_classified_the_same": [same, n],
        "success": {"per_scenario": int(off["success"].sum()), "shared": int(on["success"].sum())},
    }
    print(json.dumps({k: v for k, v in res.items() if k != "scenarios_per_s"}, indent=1))
    if a.json:
        Path(a.json).write_text(json.dumps(res, indent=1) + "\n")


if __name__ == "__main__":
    main()
