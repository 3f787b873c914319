"""What a guidance pass costs, split into its gain table and its steps
(issue 24): ``guidance.simulate`` for one batch of a campaign's scenarios on
one device, with the campaign's gain table (``guidance.gain_nodes``), with
the arrival pass's (``horizon.ARRIVAL_GAIN_NODES``) and with a 2-node table
(almost no table: what is left is the 2,225 sequential steps), and the
table alone (``guidance.gain_table``). All programs are compiled first and
timed in alternating rounds, median of ``--reps``, so that the ratios are
of one moment of the machine.

    python benchmarks/guidance_pass.py                       # campaigns/bench.yaml, batch 100
    python benchmarks/guidance_pass.py --batch 400 --json out.json

The 2-node pass is a timing device only: its gains are not the planner's.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(Path(__file__).resolve().parent))


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--campaign", default=str(ROOT / "campaigns" / "bench.yaml"))
    ap.add_argument("--batch", type=int, default=100)
    ap.add_argument("--reps", type=int, default=7)
    ap.add_argument("--json", type=Path)
    a = ap.parse_args(argv)

    import jaxplan

    jaxplan.enable_x64()
    import jax
    import jax.numpy as jnp
    from phases import scenario_inputs

    from jaxplan import cw, guidance, program
    from jaxplan.campaign import load_campaign
    from jaxplan.planner.horizon import ARRIVAL_GAIN_NODES
    from jaxplan.potential import safe_norm

    camp = load_campaign(a.campaign)
    gp = camp.grid()[0]
    grid = program.static_of(gp).grid
    B = a.batch
    p, _ = jax.jit(jax.vmap(lambda s: scenario_inputs(camp, gp, s)))(jnp.arange(B, dtype=jnp.int32))
    g = p.guidance

    def table(g, nodes):
        A, Bm = cw.matrices(g.n)
        d0 = jnp.maximum(safe_norm(g.r0 - g.station), g.d_min)
        return guidance.gain_table(A, Bm, d0, g.d_min, g.u_max, nodes)

    M = grid.gain_nodes
    if not M:
        sys.exit(f"{a.campaign}: guidance.gain_nodes = 0 (a Riccati solve per update): no table to split off")
    M_arr = min(M, ARRIVAL_GAIN_NODES)  # as horizon.timeline gives the arrival pass
    progs = {
        f"pass, {M}-node table (the flown pass)": lambda g: guidance.simulate(g, grid),
        f"pass, {M_arr}-node table (the arrival pass)": lambda g: guidance.simulate(
            g, grid._replace(gain_nodes=M_arr)
        ),
        "pass, 2-node table (the steps alone, nearly)": lambda g: guidance.simulate(
            g, grid._replace(gain_nodes=2)
        ),
        f"{M}-node gain table alone": lambda g: table(g, M),
    }
    fns = {k: jax.jit(jax.vmap(f)) for k, f in progs.items()}
    for f in fns.values():
        jax.block_until_ready(f(g))
    ts = {k: [] for k in fns}
    for _ in range(a.reps):
        for k, f in fns.items():
            t0 = time.perf_counter()
            jax.block_until_ready(f(g))
            ts[k].append(time.perf_counter() - t0)
    med = {k: statistics.median(v) for k, v in ts.items()}
    first = next(iter(med))
    print(f"{camp.name}: batch {B}, {grid.n_steps} guidance steps, median of {a.reps} alternating rounds")
    for k, s in med.items():
        print(f"  {k:<48} {1e3 * s / B:7.3f} ms/scenario  {s / med[first]:6.3f} of the flown pass")
    out = {
        "campaign": str(a.campaign),
        "batch": B,
        "reps": a.reps,
        "n_steps": grid.n_steps,
        "ms_per_scenario": {k: 1e3 * s / B for k, s in med.items()},
    }
    if a.json:
        a.json.write_text(json.dumps(out, indent=2) + "\n")
    return out


if __name__ == "__main__":
    main()
