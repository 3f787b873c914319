"""Whole sweeps of the benchmark campaign at several sizes: wall time after
compilation and peak memory, each size in its own fresh process; with
``--dask``, the same sweeps on a Dask ``LocalCluster`` of that many workers
too, and whether its results file is bit-identical to the local one.

    python benchmarks/sweep_scale.py                       # 1,000 and 10,000 scenarios
    python benchmarks/sweep_scale.py --sizes 1000 10000 --dask 2 --json benchmarks/sweep-scale-cpu2.json

Each child process loads ``campaigns/bench.yaml`` with ``scenarios`` set to
the size, compiles the planner program on one batch (the persistent cache is
not used, so the compile time is a cold one), then times ``run_sweep`` into a
temporary HDF5 file: every chunk planned, written and flushed, as
``jaxplan sweep`` does (one CPU device per core, the batch sharded over
them). Peak memory is the child's maximum resident set
(``wait4``), so it covers the whole process: JAX, the compiled program and
the results file. Flat memory means the sweep streams chunks to the file
instead of holding the campaign.

The Dask child runs ``run_sweep(..., executor="dask")``: a ``LocalCluster``
of spawned single-thread workers, each planning whole chunks of ``batch``
scenarios on one CPU device. Its workers compile in their own processes, so
the child first runs a two-chunk Dask sweep that fills a fresh persistent
cache, and times the second, whose workers load the program from it (as a
user's second sweep would). Each child prints the SHA-256 of every dataset
of its file except the ``wall`` columns (``tests/files.assert_same_file``'s
comparison), and the parent compares the two.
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


def _digest(path) -> str:
    import hashlib

    from jaxplan.store import read

    h = hashlib.sha256()
    for k, v in sorted(read(path).items()):
        if "wall" not in k:
            h.update(f"{k} {v.dtype} {v.shape}".encode())
            h.update(v.tobytes())
    return h.hexdigest()


def _one(n: int, workers: int = 0) -> None:
    import jaxplan

    jaxplan.enable_x64()
    if workers:
        jaxplan.enable_compile_cache()  # the child's fresh $JAXPLAN_CACHE_DIR, shared by its workers
    else:
        jaxplan.use_all_cores()  # as `jaxplan sweep` does
    import numpy as np

    from jaxplan.campaign import campaign_from_dict
    from jaxplan.config import read_yaml
    from jaxplan.sweep import run_scenarios, run_sweep

    data = read_yaml(ROOT / "campaigns" / "bench.yaml")
    data["scenarios"] = n
    camp = campaign_from_dict(data, default_name="bench")
    quiet = open(os.devnull, "w")
    kw = dict(executor="dask", n_workers=workers) if workers else {}
    with tempfile.TemporaryDirectory() as d:
        t0 = time.perf_counter()
        if workers:  # the workers compile and fill the cache
            warm = campaign_from_dict({**data, "scenarios": 2 * camp.batch}, default_name="bench")
            run_sweep(warm, Path(d) / "warm.h5", stream=quiet, **kw)
        else:
            run_scenarios(camp, 0, np.arange(camp.batch))  # compile
        t_compile = time.perf_counter() - t0
        t0 = time.perf_counter()
        out = run_sweep(camp, Path(d) / "bench.h5", stream=quiet, **kw)
        wall = time.perf_counter() - t0
        size = out.stat().st_size
        digest = _digest(out)
    r = {"scenarios": n, "executor": f"dask, {workers} workers" if workers else "local"}
    r |= {"compile_s": t_compile, "sweep_s": wall, "file_mib": size / 2**20, "sha256": digest}
    print(json.dumps(r))


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--sizes", type=int, nargs="+", default=[1000, 10000])
    ap.add_argument("--dask", type=int, default=0, metavar="WORKERS", help="also on a LocalCluster")
    ap.add_argument("--json", type=Path)
    ap.add_argument("--one", type=int, help=argparse.SUPPRESS)
    ap.add_argument("--workers", type=int, default=0, help=argparse.SUPPRESS)
    a = ap.parse_args()
    if a.one:
        _one(a.one, a.workers)
        return
    rows = []
    for n in a.sizes:
        local = None
        for workers in (0, a.dask) if a.dask else (0,):
            with tempfile.TemporaryDirectory() as cache:
                env = dict(os.environ, JAXPLAN_CACHE_DIR=cache)
                if not workers:
                    env["JAXPLAN_NO_CACHE"] = "1"
                cmd = [sys.executable, __file__, "--one", str(n), "--workers", str(workers)]
                p = subprocess.Popen(cmd, stdout=subprocess.PIPE, text=True, env=env)
                out = p.stdout.read()
                _, status, ru = os.wait4(p.pid, 0)
            if status != 0:
                sys.exit(f"size {n}, {workers} Dask workers: child failed ({status})")
            r = json.loads(out.strip().splitlines()[-1])
            r["scenarios_per_s"] = round(n / r["sweep_s"], 2)
            r["peak_rss_mib"] = round(ru.ru_maxrss / 1024)  # the child; Dask's workers are not counted
            if workers:
                r["bit_identical_to_local"] = r["sha256"] == local
            else:
                local = r["sha256"]
            r = {k: round(v, 2) if isinstance(v, float) else v for k, v in r.items()}
            rows.append(r)
            print(json.dumps(r), flush=True)
    if a.json:
        a.json.write_text(json.dumps(rows, indent=2) + "\n")


if __name__ == "__main__":
    main()
