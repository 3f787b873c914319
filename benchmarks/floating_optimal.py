"""Can a joint path keep a free-floating base still? (issue 23) For each of
the first scenarios of a campaign (planned free-flying): the path from
θ(t_start) to the planned capture configuration is optimised (optax Adam)
to keep the base's peak rotation small. The path is the straight one plus
``--harmonics`` sine modes per joint (zero at both ends); the rotation is
the path integral of C(θ) dθ, C = −(H_b⁻¹ H_bm)_ω (the momentum ~0 at
t_start), composed over 300 steps; the objective is a soft maximum of the
rotation angle, with penalties on each joint's travel above ``--travel``
rad (θ̇_MAX · the arm phase, with a margin) and on |θ| above 4.6 rad.
Collisions, the base's translation and the capture IK on the rotated base
are left out: an existence probe, not a planner.

    python benchmarks/floating_optimal.py campaigns/envisat.yaml --n 8 \\
        --json benchmarks/floating-optimal-envisat-cpu2.json
"""

from __future__ import annotations

import argparse
import json
import time

import jaxplan

jaxplan.enable_x64()

import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402
import optax  # noqa: E402
from floating_paths import path_rotation, planned  # noqa: E402

STEPS = 300


def probe(C, q0, qf, key, harmonics, travel_max, iters, lr):
    sv = jnp.linspace(0.0, 1.0, STEPS + 1)
    basis = jnp.stack([jnp.sin((j + 1) * jnp.pi * sv) for j in range(harmonics)], 1)

    def path(c):
        return q0 + sv[:, None] * (qf - q0) + basis @ c

    def rotation(c):
        qs = path(c)
        return path_rotation(C, qs, peak=False), jnp.sum(jnp.abs(jnp.diff(qs, axis=0)), axis=0), qs

    def loss(c):
        ang, travel, qs = rotation(c)
        soft = 0.02 * jnp.log(jnp.mean(jnp.exp(ang / 0.02)))
        return (
            soft
            + 10 * jnp.sum(jax.nn.relu(travel - travel_max) ** 2)
            + 10 * jnp.sum(jax.nn.relu(jnp.abs(qs) - 4.6) ** 2)
        )

    opt = optax.adam(lr)
    c = 0.1 * jax.random.normal(key, (harmonics, q0.shape[0]), q0.dtype)

    def it(carry, _):
        c, st = carry
        g = jax.grad(loss)(c)
        up, st = opt.update(g, st)
        return (optax.apply_updates(c, up), st), None

    (c, _), _ = jax.lax.scan(it, (c, opt.init(c)), None, length=iters)
    ang, travel, _ = rotation(c)
    return jnp.max(ang), jnp.max(travel)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("campaign")
    ap.add_argument("--n", type=int, default=8)
    ap.add_argument("--harmonics", type=int, default=6)
    ap.add_argument("--travel", type=float, default=10.0, help="largest travel per joint, rad")
    ap.add_argument("--iters", type=int, default=300)
    ap.add_argument("--lr", type=float, default=0.02)
    ap.add_argument("--json")
    a = ap.parse_args()
    out, C = planned(a.campaign, a.n)
    run = jax.jit(lambda q0, qf, k: probe(C, q0, qf, k, a.harmonics, a.travel, a.iters, a.lr))
    rows = []
    for i in range(a.n):
        t = time.time()
        q0, qf = jnp.asarray(out["q_way"][i, 0]), jnp.asarray(out["q_way"][i, -1])
        pk, tr = (float(x) for x in run(q0, qf, jax.random.key(0)))
        rows.append({"row": i, "peak_rotation_deg": float(np.rad2deg(pk)), "max_travel_rad": tr})
        dt = time.time() - t
        print(f"{i}: peak base rotation {np.rad2deg(pk):.2f} deg, joint travel {tr:.2f} rad ({dt:.0f} s)")
    pk = np.array([r["peak_rotation_deg"] for r in rows])
    res = {"campaign": a.campaign, "args": vars(a), "rows": rows, "under_8.6_deg": int(np.sum(pk < 8.6))}
    print(f"peak rotation under the 8.6 deg FoV margin: {res['under_8.6_deg']} of {a.n}")
    if a.json:
        with open(a.json, "w") as f:
            json.dump(res, f, indent=1)


if __name__ == "__main__":
    main()
