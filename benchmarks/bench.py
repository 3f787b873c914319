"""Throughput of the planner on the benchmark campaign (campaigns/bench.yaml).

    python benchmarks/bench.py                 # 5 timed batches of the campaign's batch width
    python benchmarks/bench.py --batches 10 --json benchmarks/bench.json

Measured in one run, side by side:

- compile time of the planner program (tracing and lowering included), cold
  (empty persistent cache) and warm (the cache filled by the cold run: the
  XLA executable and the traced program, ``program._exported``), each in a
  fresh process, for bench.yaml and for the smoke campaign;
- scenarios/s end to end after compilation (median over the timed batches);
- NOISBPP cost evaluations/s: scenarios/s × (N_int − 1) steps × 2 N_S samples
  (configurations and velocities);
- achieved GFLOP/s against the measured rate of a dense float64 matrix
  product on this machine, FLOPs from XLA's ``cost_analysis()``: of the
  whole planner program (a lower bound: the analysis counts a loop body
  once, not once per trip, so the scans of guidance, NOISBPP and IK are
  under-counted), and of the NOISBPP sample-scoring kernel alone
  (``_kernel_rate``: the two cost functions on one cloud each per scenario,
  a loop-free program whose count is exact; each scenario with its own base
  pose, previous waypoint and aim as data, ``cloud_terms.sample_clouds``,
  so that XLA folds no constant pose into it), with the plain terms and with
  the guided mode's, which the default planner runs, and the scenarios/s
  each would allow if it took all the time;
- peak resident memory of the process.

- the same workload by the plain NumPy implementation
  (``benchmarks/numpy_ref.py``), scenario by scenario, with its sample
  clouds scored in a Python loop and vectorised over the samples (medians of
  ``--numpy-loop`` and ``--numpy-vector`` scenarios), and jaxplan's speed-up
  over each as ratios of scenarios/s measured in this run.

The scaling plots are ``benchmarks/scaling.py``.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _lowered(camp):
    """The planner program of the campaign's base grid point, lowered for one batch."""
    import jax.numpy as jnp
    import numpy as np

    from jaxplan.program import _program, program_values

    gp = camp.grid()[0]
    base = {k: jnp.asarray(v) for k, v in program_values(gp).items()}
    ids = jnp.asarray(np.arange(camp.batch), jnp.int32)
    return _program(camp, gp).lower(base, jnp.asarray(0, jnp.int32), ids)


def _compile_only(cache: str, campaign: str) -> None:
    """In a fresh process with the persistent cache at ``cache``: the time
    from nothing to a compiled planner program (tracing, lowering and XLA
    compilation, or what the program and XLA caches spare of them), as the
    first batch's wall time minus a second, identical batch's. Prints seconds."""
    import jaxplan

    jaxplan.enable_x64()
    jaxplan.enable_compile_cache(cache)
    import numpy as np

    from jaxplan.campaign import load_campaign
    from jaxplan.program import run_scenarios

    camp = load_campaign(ROOT / "campaigns" / campaign)
    ids = np.arange(camp.batch)
    t0 = time.perf_counter()
    run_scenarios(camp, 0, ids)
    t1 = time.perf_counter()
    run_scenarios(camp, 0, ids)
    t2 = time.perf_counter()
    print(json.dumps({"compile_s": (t1 - t0) - (t2 - t1)}))


def _cold_warm(campaign: str) -> tuple[float, float]:
    """Compile seconds of a campaign's program in two fresh processes: with
    an empty persistent cache, then with the cache the first one filled."""
    with tempfile.TemporaryDirectory() as cache:
        env = {k: v for k, v in os.environ.items() if k != "JAXPLAN_NO_CACHE"}
        cmd = [sys.executable, __file__, "--compile-only", cache, "--campaign", campaign]
        out = [
            json.loads(subprocess.run(cmd, capture_output=True, text=True, env=env, check=True).stdout)[
                "compile_s"
            ]
            for _ in range(2)
        ]
    return out[0], out[1]


def _matmul_gflops(n: int = 1500, reps: int = 5) -> float:
    import jax
    import jax.numpy as jnp
    import numpy as np

    a = jnp.asarray(np.random.default_rng(0).normal(size=(n, n)))
    f = jax.jit(lambda x, y: x @ y)
    f(a, a).block_until_ready()
    ts = []
    for _ in range(reps):
        t0 = time.perf_counter()
        f(a, a).block_until_ready()
        ts.append(time.perf_counter() - t0)
    return 2 * n**3 / sorted(ts)[len(ts) // 2] / 1e9


def _kernel_rate(camp, reps: int = 31) -> dict:
    """Achieved GFLOP/s of the NOISBPP sample-scoring kernel alone: the two
    cost functions (``planner.config_cost``, ``planner.velocity_cost``) on
    one cloud of N_S configurations and one of N_S velocities for each of a
    batch of scenarios, FLOPs from XLA's ``cost_analysis()`` of that
    loop-free program (exact there, unlike the planner program's, whose
    loop bodies it counts once).

    Twice: with the plain terms (``kernel_*``, the seed's costs, one FK per
    configuration) and with the guided mode's (``kernel_guided_*``: also
    the clearance at the segment midpoint and braking point, the midpoint's
    manipulability, the segment's excursion and midpoint clearance), which
    is what the default planner (``planner.sampling: guided``) runs.
    ``*_allows_scenarios_per_s`` is the rate at which a scenario's
    (N_int − 1)·2·N_S evaluations would take all the time."""
    import jax
    import jax.numpy as jnp
    import numpy as np
    from cloud_terms import cost_kernels, sample_clouds

    s = camp.scenario
    p, data, dt = sample_clouds(camp)
    B, n_s = camp.batch, s.planner.n_samples
    per_scenario = (s.planner.n_int - 1) * 2 * n_s
    out = {}
    for prefix, guided in (("kernel", False), ("kernel_guided", True)):
        costs = cost_kernels(p, dt, guided)

        def kernel(*d, costs=costs):
            return jnp.min(costs["config"](*d)), jnp.min(costs["velocity"](*d))

        f = jax.jit(jax.vmap(kernel))
        ca = f.lower(*data).compile().cost_analysis()
        ca = ca[0] if isinstance(ca, list | tuple) else ca
        jax.block_until_ready(f(*data))
        ts = []
        for _ in range(reps):
            t0 = time.perf_counter()
            jax.block_until_ready(f(*data))
            ts.append(time.perf_counter() - t0)
        t = float(np.median(ts))
        flops = float(ca.get("flops", float("nan")))
        out |= {
            f"{prefix}_flop_per_sample": round(flops / (2 * B * n_s)),
            f"{prefix}_transcendentals_per_sample": round(
                float(ca.get("transcendentals", 0.0)) / (2 * B * n_s)
            ),
            f"{prefix}_evals_per_s": round(2 * B * n_s / t),
            f"{prefix}_gflops": round(flops / t / 1e9, 2),
            f"{prefix}_allows_scenarios_per_s": round(2 * B * n_s / t / per_scenario),
        }
    return out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--batches", type=int, default=5, help="timed batches after compilation")
    ap.add_argument("--json", type=Path, help="write the table as JSON here")
    ap.add_argument("--numpy-loop", type=int, default=3, help="scenarios for the NumPy loop reference")
    ap.add_argument(
        "--numpy-vector", type=int, default=6, help="scenarios for the vectorised NumPy reference"
    )
    ap.add_argument("--compile-only", metavar="CACHE", help=argparse.SUPPRESS)
    ap.add_argument("--campaign", default="bench.yaml", help=argparse.SUPPRESS)
    a = ap.parse_args()
    if a.compile_only:
        _compile_only(a.compile_only, a.campaign)
        return

    cold, warm = _cold_warm("bench.yaml")
    smoke_cold, smoke_warm = _cold_warm("smoke.yaml")

    import jaxplan

    jaxplan.enable_x64()
    import jax
    import numpy as np

    from jaxplan.campaign import load_campaign
    from jaxplan.program import run_scenarios

    camp = load_campaign(ROOT / "campaigns" / "bench.yaml")
    s = camp.scenario
    W = camp.batch
    run_scenarios(camp, 0, np.arange(W))  # compile (and warm up)
    ts = []
    for b in range(a.batches):
        t0 = time.perf_counter()
        run_scenarios(camp, 0, np.arange(W * (b + 1), W * (b + 2)))
        ts.append(time.perf_counter() - t0)
    t_batch = float(np.median(ts))
    scen_s = W / t_batch
    n_int, n_s = s.planner.n_int, s.planner.n_samples
    evals = scen_s * (n_int - 1) * 2 * n_s

    # The plain NumPy reference (benchmarks/numpy_ref.py) on the first
    # scenarios of the same campaign, in this run.
    sys.path.insert(0, str(Path(__file__).parent))
    import numpy_ref

    _, t_loop = numpy_ref.run(camp, range(a.numpy_loop), "loop")
    _, t_vec = numpy_ref.run(camp, range(a.numpy_vector), "vector")
    np_loop_s, np_vec_s = 1.0 / float(np.median(t_loop)), 1.0 / float(np.median(t_vec))

    compiled = _lowered(camp).compile()
    ca = compiled.cost_analysis()
    ca = ca[0] if isinstance(ca, list | tuple) else ca
    flops = float(ca.get("flops", float("nan")))
    gflops = flops / t_batch / 1e9
    mm = _matmul_gflops()
    kern = _kernel_rate(camp)
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024  # MiB on Linux

    table = {
        "machine": f"{platform.machine()}, {os.cpu_count()} CPUs, Python {platform.python_version()}, "
        f"jax {jax.__version__}",
        "workload": f"campaigns/bench.yaml: N = {len(s.arm.q0)} joints, N_S = {n_s}, N_int = {n_int}, "
        f"batch {W}",
        "compile_cold_s": round(cold, 2),
        "compile_warm_s": round(warm, 2),
        "smoke_compile_cold_s": round(smoke_cold, 2),
        "smoke_compile_warm_s": round(smoke_warm, 2),
        "batch_s_median": round(t_batch, 3),
        "batch_s_all": [round(t, 3) for t in ts],
        "scenarios_per_s": round(scen_s, 2),
        "numpy_loop_scenarios_per_s": round(np_loop_s, 4),
        "numpy_vector_scenarios_per_s": round(np_vec_s, 4),
        "speedup_vs_numpy_loop": round(scen_s / np_loop_s, 1),
        "speedup_vs_numpy_vector": round(scen_s / np_vec_s, 1),
        "cost_evals_per_s": round(evals),
        "program_gflop_per_batch": round(flops / 1e9, 2),
        "achieved_gflops": round(gflops, 2),
        "matmul_f64_gflops": round(mm, 2),
        "fraction_of_matmul": round(gflops / mm, 4),
        **kern,
        "kernel_fraction_of_matmul": round(kern["kernel_gflops"] / mm, 4),
        "kernel_guided_fraction_of_matmul": round(kern["kernel_guided_gflops"] / mm, 4),
        "peak_rss_mib": round(rss),
    }
    w = max(len(k) for k in table)
    for k, v in table.items():
        print(f"{k:<{w}}  {v}")
    if a.json:
        a.json.write_text(json.dumps(table, indent=2) + "\n")


if __name__ == "__main__":
    main()
