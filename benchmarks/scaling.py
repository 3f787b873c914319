"""How throughput grows with N_S, with the chunk (batch) size and with the
number of CPU devices, on ``campaigns/bench.yaml`` (SPEC §6, issue 6).

    python benchmarks/scaling.py --out benchmarks/scaling-cpu2.png --json benchmarks/scaling-cpu2.json

Each point runs in a fresh process: the program is compiled on one batch
(not timed), then ``--reps`` batches are timed and the median is reported as
scenarios/s. With D > 1 devices (``jax_num_cpu_devices``) the scenario axis
of each batch is sharded over them (``NamedSharding``, one slice of the batch
per device, the program partitioned by XLA); with D = 1 the batch runs on
one device and XLA's own intra-op threads use the cores. Comparing the two
is how SPEC §7 chooses between sharding and XLA threads.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _point(n_samples: int, batch: int, devices: int, reps: int) -> dict:
    import jax

    jax.config.update("jax_num_cpu_devices", devices)
    import jaxplan

    jaxplan.enable_x64()
    import jax.numpy as jnp
    import numpy as np

    from jaxplan.campaign import campaign_from_dict
    from jaxplan.config import read_yaml
    from jaxplan.program import _program, program_values

    data = read_yaml(ROOT / "campaigns" / "bench.yaml")
    data.setdefault("scenario", {}).setdefault("planner", {})["n_samples"] = n_samples
    data["batch"] = batch
    camp = campaign_from_dict(data, default_name="bench")
    gp = camp.grid()[0]
    fn = _program(camp, gp)
    base = {k: jnp.asarray(v) for k, v in program_values(gp).items()}
    g = jnp.asarray(0, jnp.int32)

    def ids(k):  # the program takes (devices, batch / devices) ids on more than one device
        x = np.arange(k * batch, (k + 1) * batch, dtype=np.int32)
        return x.reshape(devices, -1) if devices > 1 else x

    jax.block_until_ready(fn(base, g, ids(0)))  # compile
    ts = []
    for k in range(1, reps + 1):
        x = ids(k)
        t0 = time.perf_counter()
        jax.block_until_ready(fn(base, g, x))
        ts.append(time.perf_counter() - t0)
    t = float(np.median(ts))
    return {
        "n_samples": n_samples,
        "batch": batch,
        "devices": len(jax.devices()),
        "batch_s": [round(x, 3) for x in ts],
        "scenarios_per_s": round(batch / t, 2),
    }


def _run(ns, batch, devices, reps):
    cmd = [sys.executable, __file__, "--point", str(ns), str(batch), str(devices), "--reps", str(reps)]
    r = subprocess.run(cmd, capture_output=True, text=True, check=True)
    row = json.loads(r.stdout.strip().splitlines()[-1])
    print(json.dumps(row), flush=True)
    return row


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--n-samples", type=int, nargs="+", default=[16, 64, 256, 1024])
    ap.add_argument("--batches", type=int, nargs="+", default=[10, 25, 50, 100, 200, 400])
    ap.add_argument("--devices", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--reps", type=int, default=3)
    ap.add_argument("--out", type=Path, default=Path("scaling.png"))
    ap.add_argument("--json", type=Path)
    ap.add_argument("--replot", type=Path, help="draw the figure from this JSON instead of measuring")
    ap.add_argument("--point", type=int, nargs=3, help=argparse.SUPPRESS)
    a = ap.parse_args()
    if a.point:
        print(json.dumps(_point(*a.point, a.reps)))
        return

    if a.replot:
        rows = json.loads(a.replot.read_text())
    else:
        rows = {
            "n_samples": [_run(n, 100, 1, a.reps) for n in a.n_samples],
            "batch": [_run(256, b, 1, a.reps) for b in a.batches],
            "devices": [_run(256, 100, d, a.reps) for d in a.devices],
        }
    if a.json:
        a.json.write_text(json.dumps(rows, indent=2) + "\n")

    from matplotlib.figure import Figure

    fig = Figure(figsize=(12, 3.8), layout="constrained")
    axs = fig.subplots(1, 3)
    for ax, (key, label, log) in zip(
        axs,
        [
            ("n_samples", "N_S (batch 100, 1 device)", True),
            ("batch", "chunk (batch) size (N_S 256, 1 device)", True),
            ("devices", "CPU devices, batch sharded (N_S 256, batch 100)", False),
        ],
        strict=True,
    ):
        x = [r[key] for r in rows[key]]
        y = [r["scenarios_per_s"] for r in rows[key]]
        ax.plot(x, y, "o-")
        if log:
            ax.set_xscale("log", base=2)
        ax.set_xticks(x, [str(v) for v in x])
        ax.set_xlabel(label)
        ax.set_ylabel("scenarios/s (median)")
        ax.set_ylim(0, max(y) * 1.15)
        ax.grid(alpha=0.3)
    reps = len(rows["batch"][0]["batch_s"])
    fig.suptitle(
        f"jaxplan throughput on campaigns/bench.yaml (7 joints, float64), median of {reps} batches per point"
    )
    fig.savefig(a.out, dpi=110)
    print(f"wrote {a.out}")


if __name__ == "__main__":
    main()
