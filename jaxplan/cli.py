"""Command-line interface: ``jaxplan`` and ``python -m jaxplan``.

Thin layer: parse arguments, call one library function, print. User errors
print one line on stderr and exit with status 2, without a traceback.
"""

from __future__ import annotations

import argparse
import sys
import time

from . import __version__


class UserError(Exception):
    """A problem with the user's input: reported in one line, exit status 2."""


def _cmd_guidance(args) -> int:
    import jax
    import jax.numpy as jnp
    import numpy as np

    from . import enable_x64

    enable_x64()
    from . import guidance, los
    from .scenario import default_scenario, guidance_grid, guidance_params

    if args.batch < 0:
        raise UserError(f"--batch: must be >= 0, got {args.batch}")
    s = default_scenario()
    p = guidance_params(s)
    grid = guidance_grid(s)
    t0 = time.perf_counter()
    res = jax.tree_util.tree_map(
        lambda x: x[0], guidance.simulate_batch(jax.tree_util.tree_map(lambda x: x[None], p), grid)
    )
    jax.block_until_ready(res)
    t_single = time.perf_counter() - t0

    n_arr = int(res.i_arrival)
    R, _ = jax.vmap(los.los_attitude)(res.x[: n_arr + 1, :3], res.x[: n_arr + 1, 3:])
    fov = jnp.deg2rad(s.chaser.fov_deg)
    margin = jax.vmap(los.fov_margin, in_axes=(0, 0, None, None))(
        R, res.x[: n_arr + 1, :3], s.target.radius, fov
    )
    u_max = s.chaser.f_max / s.chaser.mass
    print(f"jaxplan {__version__}: adaptive LQR/APF guidance of the default scenario")
    print(f"  start r0 = {tuple(s.chaser.r0)} m, station = {tuple(s.guidance.station)} m")
    print(f"  reached station       : {bool(res.arrived)}")
    print(f"  arrival time          : {float(res.t_arrival):.1f} s (t_max {s.guidance.t_max:.0f} s)")
    print(f"  delta-v (L1 / L2)     : {float(res.delta_v):.4f} / {float(res.delta_v_l2):.4f} m/s")
    print(f"  min keep-out h        : {float(res.min_keep_out_h):+.4f} (< 0 is a collision)")
    print(f"  peak |u_i| / u_MAX    : {float(np.abs(res.u).max() / u_max):.3f}")
    print(f"  steps in saturation   : {100 * float(res.saturation_frac):.1f} %")
    print(f"  worst FoV margin      : {float(np.rad2deg(margin.min())):.2f} deg")
    print(f"  wall time (compile+run): {t_single:.2f} s")

    if args.batch:
        key = jax.random.key(args.seed)
        k1, k2 = jax.random.split(key)
        direc = jax.random.normal(k1, (args.batch, 3))
        direc = direc / jnp.linalg.norm(direc, axis=1, keepdims=True)
        # Uniform in the 30-100 m shell: radius^3 uniform.
        u = jax.random.uniform(k2, (args.batch,))
        rad = (30.0**3 + u * (100.0**3 - 30.0**3)) ** (1.0 / 3.0)
        pb = jax.tree_util.tree_map(lambda x: jnp.broadcast_to(x, (args.batch,) + x.shape), p)
        pb = pb._replace(r0=direc * rad[:, None])
        t0 = time.perf_counter()
        rb = guidance.simulate_batch(pb, grid)
        jax.block_until_ready(rb)
        dt = time.perf_counter() - t0
        arrived = np.asarray(rb.arrived)
        dv = np.asarray(rb.delta_v)[arrived]
        print(f"\n  batch of {args.batch} starts, uniform in the 30-100 m shell (seed {args.seed}):")
        print(f"    reached station     : {arrived.sum()} / {args.batch}")
        print(f"    entered keep-out    : {(np.asarray(rb.min_keep_out_h) < 0).sum()}")
        if dv.size:
            print(
                f"    delta-v L1 (m/s)    : median {np.median(dv):.3f}, "
                f"5-95% {np.percentile(dv, 5):.3f}-{np.percentile(dv, 95):.3f}"
            )
            ta = np.asarray(rb.t_arrival)[arrived]
            print(f"    arrival time (s)    : median {np.median(ta):.0f}, max {ta.max():.0f}")
        print(f"    wall time           : {dt:.2f} s")
    return 0


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(
        prog="jaxplan",
        description="Batched capture planning for a free-flying space manipulator.",
    )
    ap.add_argument("--version", action="version", version=f"jaxplan {__version__}")
    sub = ap.add_subparsers(dest="command", required=True)
    g = sub.add_parser(
        "guidance",
        help="run the adaptive LQR/APF guidance of the default scenario and print its metrics",
    )
    g.add_argument("--batch", type=int, default=0, help="also run N random starts in a 30-100 m shell")
    g.add_argument("--seed", type=int, default=0, help="seed of the random starts")
    g.set_defaults(func=_cmd_guidance)
    return ap


def main(argv: list[str] | None = None) -> int:
    ap = build_parser()
    args = ap.parse_args(argv)
    try:
        return args.func(args)
    except UserError as e:
        print(f"jaxplan: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("jaxplan: interrupted", file=sys.stderr)
        return 130


def entry() -> None:
    sys.exit(main())
