"""Whole sweeps of the benchmark campaign at several sizes: wall time after
compilation and peak memory, each size in its own fresh process.

    python benchmarks/sweep_scale.py                       # 1,000 and 10,000 scenarios
    python benchmarks/sweep_scale.py --sizes 1000 10000 --json benchmarks/sweep-scale-cpu2.json

Each child process loads ``campaigns/bench.yaml`` with ``scenarios`` set to
the size, compiles the planner program on one batch (the persistent cache is
not used, so the compile time is a cold one), then times ``run_sweep`` into a
temporary HDF5 file: every chunk planned, written and flushed, as
``jaxplan sweep`` does (one CPU device per core, the batch sharded over
them). Peak memory is the child's maximum resident set
(``wait4``), so it covers the whole process: JAX, the compiled program and
the results file. Flat memory means the sweep streams chunks to the file
instead of holding the campaign.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _one(n: int) -> None:
    import jaxplan

    jaxplan.enable_x64()
    jaxplan.use_all_cores()  # as `jaxplan sweep` does
    import numpy as np

    from jaxplan.campaign import campaign_from_dict
    from jaxplan.config import read_yaml
    from jaxplan.sweep import run_scenarios, run_sweep

    data = read_yaml(ROOT / "campaigns" / "bench.yaml")
    data["scenarios"] = n
    camp = campaign_from_dict(data, default_name="bench")
    t0 = time.perf_counter()
    run_scenarios(camp, 0, np.arange(camp.batch))  # compile
    t_compile = time.perf_counter() - t0
    with tempfile.TemporaryDirectory() as d:
        t0 = time.perf_counter()
        out = run_sweep(camp, Path(d) / "bench.h5", stream=open(os.devnull, "w"))
        wall = time.perf_counter() - t0
        size = out.stat().st_size
    print(json.dumps({"scenarios": n, "compile_s": t_compile, "sweep_s": wall, "file_mib": size / 2**20}))


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--sizes", type=int, nargs="+", default=[1000, 10000])
    ap.add_argument("--json", type=Path)
    ap.add_argument("--one", type=int, help=argparse.SUPPRESS)
    a = ap.parse_args()
    if a.one:
        _one(a.one)
        return
    rows = []
    env = dict(os.environ, JAXPLAN_NO_CACHE="1")
    for n in a.sizes:
        p = subprocess.Popen(
            [sys.executable, __file__, "--one", str(n)], stdout=subprocess.PIPE, text=True, env=env
        )
        out = p.stdout.read()
        _, status, ru = os.wait4(p.pid, 0)
        if status != 0:
            sys.exit(f"size {n}: child failed ({status})")
        r = json.loads(out.strip().splitlines()[-1])
        r["scenarios_per_s"] = round(n / r["sweep_s"], 2)
        r["peak_rss_mib"] = round(ru.ru_maxrss / 1024)
        r = {k: round(v, 2) if isinstance(v, float) else v for k, v in r.items()}
        rows.append(r)
        print(json.dumps(r), flush=True)
    if a.json:
        a.json.write_text(json.dumps(rows, indent=2) + "\n")


if __name__ == "__main__":
    main()
