"""What ``planner.cloud_precision: float32`` buys (issue 24): ``planner.plan``
of a campaign's scenarios with the sample clouds' costs in float64 (the
default) and in float32, **in one process**, the two programs timed in
turn round after round, so that the machine's drift (3x within an hour on
the 2-core CI-class hosts) cancels in each round's ratio.

    python benchmarks/precision.py                   # campaigns/bench.yaml, 2 batches of 100, 9 rounds
    python benchmarks/precision.py --rounds 15 --json benchmarks/precision-cpu2.json

Prints each round's scenarios/s of both, the median ratio float32/float64,
each program's first call (compilation included), and whether the two
programs chose the same plans on the timed scenarios (every outcome field
equal). One device (XLA's intra-op threads on every core), as
``benchmarks/bench.py``.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

from phases import scenario_inputs  # noqa: E402  (benchmarks/ is the script's directory)


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--campaign", default=str(ROOT / "campaigns" / "bench.yaml"))
    ap.add_argument("--batch", type=int, default=100)
    ap.add_argument("--batches", type=int, default=2)
    ap.add_argument("--rounds", type=int, default=9)
    ap.add_argument("--json", type=Path)
    a = ap.parse_args(argv)

    import jaxplan

    jaxplan.enable_x64()
    import jax
    import jax.numpy as jnp
    import numpy as np

    from jaxplan import planner, program
    from jaxplan.campaign import load_campaign

    camp = load_campaign(a.campaign)
    gp = camp.grid()[0]
    static = program.static_of(gp)

    def inputs(sid):
        return scenario_inputs(camp, gp, sid)

    data = [
        jax.jit(jax.vmap(inputs))(jnp.arange(i * a.batch, (i + 1) * a.batch, dtype=jnp.int32))
        for i in range(a.batches)
    ]
    n = a.batch * a.batches
    runs, first, outs = {}, {}, {}
    for name, f32 in (("float64", False), ("float32", True)):
        st = static._replace(cloud_f32=f32)
        f = jax.jit(jax.vmap(lambda p, k, st=st: planner.plan(p, k, st)))
        t0 = time.perf_counter()
        outs[name] = [jax.block_until_ready(f(*d)) for d in data]
        first[name] = time.perf_counter() - t0
        runs[name] = f
    same = all(
        np.array_equal(np.asarray(x), np.asarray(y), equal_nan=True)
        for o64, o32 in zip(outs["float64"], outs["float32"], strict=True)
        for x, y in zip(jax.tree_util.tree_leaves(o64), jax.tree_util.tree_leaves(o32), strict=True)
    )
    rate = {k: [] for k in runs}
    for r in range(a.rounds):
        order = list(runs.items()) if r % 2 == 0 else list(runs.items())[::-1]  # who goes first alternates
        for name, f in order:
            t0 = time.perf_counter()
            for d in data:
                jax.block_until_ready(f(*d))
            rate[name].append(n / (time.perf_counter() - t0))
        line = "  ".join(f"{k} {v[-1]:.1f}" for k, v in rate.items())
        print(f"round {r}: {line} scenarios/s", flush=True)
    ratios = [b / a_ for a_, b in zip(rate["float64"], rate["float32"], strict=True)]
    out = {
        "campaign": os.path.relpath(Path(a.campaign).resolve(), ROOT),
        "machine": platform.processor() or platform.machine(),
        "scenarios_per_round": n,
        "rounds": a.rounds,
        "median_scen_per_s": {k: round(statistics.median(v), 1) for k, v in rate.items()},
        "median_ratio_float32_over_float64": round(statistics.median(ratios), 3),
        "ratio_range": [round(min(ratios), 3), round(max(ratios), 3)],
        "first_call_s_compile_included_float64_first": {k: round(v, 1) for k, v in first.items()},
        "outcomes_identical": bool(same),
    }
    print(json.dumps(out, indent=2))
    if a.json:
        a.json.write_text(json.dumps(out, indent=2) + "\n")
    return out


if __name__ == "__main__":
    main()
