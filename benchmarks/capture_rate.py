"""Capture rate of the default scenario over the dispersions of issue 3.

Dispersions: tumble rate uniform in 0.5-2.7 deg/s about a uniformly random
axis, a uniformly random target attitude, a start position uniform in the
30-100 m shell. Prints the success rate with its 95% Wilson interval and the
count of each failure mode.

    python benchmarks/capture_rate.py --n 200 --sampling guided
    python benchmarks/capture_rate.py --n 200 --sampling uniform  # the plain algorithm

(The campaign runner of issue 4 will replace this script.)
"""

from __future__ import annotations

import argparse
import math
import time

import jaxplan

jaxplan.enable_x64()

import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402
from scipy.spatial.transform import Rotation  # noqa: E402

from jaxplan import planner, scenario  # noqa: E402


def wilson(k: int, n: int, z: float = 1.959964) -> tuple[float, float]:
    p = k / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return centre - half, centre + half


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--n", type=int, default=200)
    ap.add_argument("--sampling", default="guided", choices=["guided", "uniform"])
    ap.add_argument("--n-samples", type=int, default=256)
    ap.add_argument("--dt-int", type=float, default=5.0)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--station", default="facing", choices=["facing", "fixed"])
    a = ap.parse_args()
    s = scenario.default_scenario().replace(
        planner={"sampling": a.sampling, "n_samples": a.n_samples, "dt_int": a.dt_int},
        guidance={"station_mode": a.station},
    )
    p, st = scenario.plan_inputs(s)
    n = a.n
    rng = np.random.default_rng(a.seed)
    pb = jax.tree_util.tree_map(lambda x: jnp.broadcast_to(x, (n,) + x.shape), p)
    d = rng.normal(size=(n, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    rad = (30.0**3 + rng.uniform(size=n) * (100.0**3 - 30.0**3)) ** (1 / 3)
    ax = rng.normal(size=(n, 3))
    ax /= np.linalg.norm(ax, axis=1, keepdims=True)
    pb = pb._replace(
        guidance=pb.guidance._replace(r0=jnp.asarray(d * rad[:, None])),
        tq0=jnp.asarray(Rotation.random(n, random_state=rng.integers(1 << 31)).as_quat()),
        omega0=jnp.asarray(ax * np.deg2rad(rng.uniform(0.5, 2.7, n))[:, None]),
    )
    keys = jax.random.split(jax.random.key(a.seed), n)
    t0 = time.perf_counter()
    o = planner.plan_batch(pb, keys, st)
    jax.block_until_ready(o)
    wall = time.perf_counter() - t0
    k = int(np.asarray(o.success).sum())
    lo, hi = wilson(k, n)
    f = np.asarray(o.failures)
    print(f"station={a.station} sampling={a.sampling} N_S={a.n_samples} dt_int={a.dt_int}", end=" ")
    print(f"n={n} seed={a.seed}")
    print(f"success {k}/{n} = {k / n:.3f}, 95% Wilson [{lo:.3f}, {hi:.3f}] (wall {wall:.0f} s incl. compile)")
    for name, (bit, serious) in planner.FAILURE_MODES.items():
        print(f"  {name:<14} {'serious' if serious else 'minor':<8} {int(((f & bit) != 0).sum()):5d}")


if __name__ == "__main__":
    main()
