"""What a campaign's planner program costs to build (issue 24): tracing and
lowering (``jax.jit(...).lower``) and XLA's compilation (``.compile()``)
timed separately, with the size of the StableHLO and of the optimised HLO
text, in a fresh process with the persistent caches off.

    python benchmarks/compile_size.py                        # campaigns/smoke.yaml
    python benchmarks/compile_size.py campaigns/bench.yaml --json out.json
    PYTHONPATH=<other tree> python benchmarks/compile_size.py --no-compile   # tracing and lowering only

The optimised HLO's size follows the work XLA's CPU backend duplicates when
it fuses (see docs/scaling.md) and is steady from run to run, where the
seconds are only as steady as the machine. ``benchmarks/phases.py --sizes``
gives the same figures phase by phase.
"""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("campaign", nargs="?", default=str(ROOT / "campaigns" / "smoke.yaml"))
    ap.add_argument("--json", type=Path)
    ap.add_argument("--no-compile", action="store_true", help="trace and lower only (trace_s, lower_s)")
    a = ap.parse_args(argv)
    os.environ["JAXPLAN_NO_CACHE"] = "1"
    t0 = time.perf_counter()
    import jaxplan

    jaxplan.enable_x64()
    import jax.numpy as jnp
    import numpy as np

    from jaxplan.campaign import load_campaign
    from jaxplan.program import _program, program_values

    t_import = time.perf_counter() - t0
    camp = load_campaign(a.campaign)
    gp = camp.grid()[0]
    base = {k: jnp.asarray(v) for k, v in program_values(gp).items()}
    ids = jnp.asarray(np.arange(camp.batch), jnp.int32)
    t1 = time.perf_counter()
    traced = _program(camp, gp).trace(base, jnp.asarray(0, jnp.int32), ids)
    t_trace = time.perf_counter()
    lowered = traced.lower()
    t2 = time.perf_counter()
    out = {
        "campaign": str(a.campaign),
        "import_s": round(t_import, 2),
        "trace_s": round(t_trace - t1, 2),
        "lower_s": round(t2 - t1, 2),  # tracing included
        "stablehlo_mb": round(len(lowered.as_text()) / 1e6, 2),
    }
    if not a.no_compile:
        compiled = lowered.compile()
        out["compile_s"] = round(time.perf_counter() - t2, 2)
        out["optimised_hlo_mb"] = round(len(compiled.as_text()) / 1e6, 2)
    print(json.dumps(out))
    if a.json:
        a.json.write_text(json.dumps(out, indent=2) + "\n")
    return out


if __name__ == "__main__":
    main()
