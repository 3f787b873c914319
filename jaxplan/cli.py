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


def _cmd_plan(args) -> int:
    from . import enable_x64

    enable_x64()
    _cache(args)
    import numpy as np

    from .config import ConfigError, load_scenario
    from .planner import FAILURE_MODES
    from .runner import plan_scenario

    try:
        scn = load_scenario(args.scenario)
    except ConfigError as e:
        raise UserError(str(e)) from None
    t0 = time.perf_counter()
    o, gres = plan_scenario(scn, args.seed)
    o = type(o)(*(np.asarray(x) for x in o))
    wall = time.perf_counter() - t0
    c = scn.capture
    fails = int(o.failures)
    print(f"jaxplan {__version__}: capture plan of {args.scenario} (seed {args.seed})")
    print(f"  success                : {bool(o.success)}")
    print("  failure modes          :")
    unchecked = set() if scn.planner.dynamics_checks else {"JOINT_TORQUE", "BASE_REACTION"}
    if scn.chaser.mode == "free-floating":  # nothing holds the base
        unchecked |= {"BASE_REACTION"}
    for name, (bit, serious) in FAILURE_MODES.items():
        mark = "FAIL" if fails & bit else ("not checked" if name in unchecked else "ok")
        print(f"    {name:<14} {'serious' if serious else 'minor':<8} {mark}")
    print("  final errors (tolerance):")
    print(f"    position             : {float(o.pos_error):.3e} m   ({c.tol_position} m)")
    print(f"    attitude             : {float(o.att_error_deg):.3e} deg ({c.tol_attitude_deg} deg)")
    print(f"    velocity             : {float(o.vel_error):.3e} m/s ({c.tol_velocity} m/s)")
    print(f"    angular rate         : {float(o.rate_error_deg_s):.3e} deg/s ({c.tol_rate_deg_s} deg/s)")
    print(f"  delta-v                : {float(o.delta_v):.4f} m/s")
    print(f"  arrival / capture time : {float(o.t_arrival):.0f} s / {float(o.t_capture):.0f} s")
    print(f"  min manipulability     : {float(o.min_manipulability):.4f} m^3 (w_min {scn.planner.w_min})")
    print(f"  peak joint rate        : {float(o.peak_qd_frac):.2f} x limit")
    print(f"  peak joint accel       : {float(o.peak_qdd_frac):.2f} x limit")
    floating = scn.chaser.mode == "free-floating"
    if scn.planner.dynamics_checks:
        print(f"  peak joint torque      : {float(o.peak_tau_frac):.2f} x limit")
        if not floating:
            print(
                f"  peak base hold         : {float(o.peak_base_force_frac):.2f} x f_max, "
                f"{float(o.peak_base_torque_frac):.2f} x torque_max"
            )
    if floating:
        print(f"  peak base drift        : {float(o.peak_base_drift_deg):.2f} deg (free-floating)")
    print(f"  min clearance          : {float(o.min_clearance):.3f} m")
    print(f"  worst FoV margin       : {float(o.fov_margin_deg):.2f} deg")
    print(f"  IK                     : {int(o.ik_iters)} iterations, residual {float(o.ik_residual):.2e}")
    print(f"  wall time              : {wall:.1f} s (compile included)")
    if args.plot:
        from .plots import plot_capture

        for path in plot_capture(o, scn, gres, args.plot):
            print(f"  figure                 : {path}")
    return 0


def _load_campaign(path):
    from .campaign import campaign_from_dict, is_campaign
    from .config import ConfigError, read_yaml

    try:
        data = read_yaml(path)
        if data is not None and not is_campaign(data):
            raise UserError(
                f"{path}: a scenario file, not a campaign (no seed/scenarios/scenario/dispersions/sweep "
                "keys); run it with 'jaxplan plan', or put its sections under 'scenario:'"
            )
        from pathlib import Path

        return campaign_from_dict(data, default_name=Path(path).stem)
    except ConfigError as e:
        raise UserError(str(e)) from None


def _cache(args) -> None:
    import os

    from . import enable_compile_cache

    if not (args.no_cache or os.environ.get("JAXPLAN_NO_CACHE")):
        enable_compile_cache()


def _cmd_sweep(args) -> int:
    from . import enable_x64, use_all_cores

    enable_x64()
    if args.executor == "local":
        use_all_cores()
    _cache(args)
    from .sweep import ResultsError, SweepInterrupted, run_sweep

    camp = _load_campaign(args.campaign)
    if args.chunk is not None and args.chunk < 1:
        raise UserError(f"--chunk: must be >= 1, got {args.chunk}")
    if args.resume and args.force:
        raise UserError("--resume and --force exclude each other")
    if args.scheduler and args.executor != "dask":
        raise UserError("--scheduler: only with --executor dask")
    out = args.output or camp.output
    n = len(camp.grid()) * camp.scenarios
    import jax

    nd = jax.local_device_count() if args.executor == "local" else 1
    devs = f" x {nd} devices" if nd > 1 else ""
    print(
        f"jaxplan {__version__}: campaign '{camp.name}': {len(camp.grid())} grid point(s) x "
        f"{camp.scenarios} scenarios = {n}, batch {camp.batch}{devs}, "
        f"chunk {args.chunk or camp.batch * nd} -> {out}",
        file=sys.stderr,
    )
    t0 = time.perf_counter()
    try:
        path = run_sweep(
            camp,
            out,
            chunk=args.chunk,
            resume=args.resume,
            force=args.force,
            executor=args.executor,
            scheduler=args.scheduler,
        )
    except ResultsError as e:
        raise UserError(str(e)) from None
    except SweepInterrupted as e:
        print(f"jaxplan: {e}", file=sys.stderr)
        return 130
    print(f"wrote {path} in {time.perf_counter() - t0:.1f} s", file=sys.stderr)
    from .report import summary_table

    print(summary_table(path))
    return 0


def _cmd_report(args) -> int:
    from .report import compare_table, drivers_table, plot_report, reliability_table, summary_table
    from .store import ResultsError

    for name, v in (("--demonstrate", args.demonstrate), ("--confidence", args.confidence)):
        if not 0 < v < 1:
            raise UserError(f"{name}: must be strictly between 0 and 1, got {v}")
    try:
        print(summary_table(args.results))
        print()
        print(reliability_table(args.results, args.demonstrate, args.confidence))
        print()
        print(drivers_table(args.results))
        if args.compare:
            print()
            print(compare_table(args.results, args.compare))
        if args.plots:
            for p in plot_report(args.results, args.plots):
                print(f"figure: {p}")
    except ResultsError as e:
        raise UserError(str(e)) from None
    return 0


def _cmd_validate(args) -> int:
    from .campaign import campaign_from_dict, is_campaign
    from .config import ConfigError, read_yaml, scenario_from_dict

    try:
        data = read_yaml(args.file)
        if is_campaign(data):
            from pathlib import Path

            c = campaign_from_dict(data, default_name=Path(args.file).stem)
            print(
                f"{args.file}: valid campaign '{c.name}': {len(c.grid())} grid point(s) x {c.scenarios} "
                f"scenarios, {len(c.dispersions)} dispersed key(s), output {c.output}"
            )
        else:
            if data is not None and not isinstance(data, dict):
                raise ConfigError(args.file, data, "expected a mapping of sections")
            scenario_from_dict(data)
            print(f"{args.file}: valid scenario")
    except ConfigError as e:
        raise UserError(str(e)) from None
    return 0


def _grid_index(camp, g: int) -> int:
    n = len(camp.grid())
    if not 0 <= g < n:
        raise UserError(f"--grid: campaign '{camp.name}' has grid points 0..{n - 1}, got {g}")
    return g


def _cmd_tune(args) -> int:
    from pathlib import Path

    from . import enable_x64, use_all_cores

    enable_x64()
    use_all_cores()
    _cache(args)
    from . import tune as T

    camp = _load_campaign(args.campaign)
    g = _grid_index(camp, args.grid)
    for name, v, lo in (
        ("--steps", args.steps, 1),
        ("--train", args.train, 1),
        ("--pairs", args.pairs, 1),
        ("--holdout", args.holdout, 1),
        ("--eval-every", args.eval_every, 1),
    ):
        if v is not None and v < lo:
            raise UserError(f"{name}: must be >= {lo}, got {v}")
    for name, v in (("--sigma", args.sigma), ("--lr", args.lr)):
        if not (v > 0 and v < 1e3):
            raise UserError(f"{name}: must be > 0 (and < 1000), got {v}")
    out = Path(args.output)
    if out.suffix not in (".yaml", ".yml"):
        raise UserError(f"-o: '{out}' must name a .yaml file (the tuned scenario)")
    if out.exists() and not args.force:
        raise UserError(f"-o: '{out}' exists; pass --force to overwrite it")
    try:
        T.check_keys(camp, list(args.keys), g)
    except T.TuneError as e:
        raise UserError(str(e)) from None
    hold = args.holdout if args.holdout is not None else min(camp.scenarios, 1000)
    print(
        f"jaxplan {__version__}: tuning {len(args.keys)} key(s) of campaign '{camp.name}' (grid point {g}): "
        f"{args.steps} steps x {2 * args.pairs + 1} evaluations of {args.train} training scenarios, "
        f"held-out {hold} scenarios every {args.eval_every} steps; compiling or loading the planner program",
        file=sys.stderr,
    )
    res = T.tune(
        camp,
        args.keys,
        steps=args.steps,
        train=args.train,
        holdout=hold,
        pairs=args.pairs,
        sigma=args.sigma,
        lr=args.lr,
        eval_every=args.eval_every,
        grid=g,
        progress=T._stderr_line,
    )
    command = "jaxplan tune " + " ".join(sys.argv[2:]) if sys.argv[1:2] == ["tune"] else "jaxplan tune"
    path = T.write_yaml(out, camp, res, command, g)
    png = T.plot_tune(res, Path(args.plots or out.parent) / "tune.png")
    print(T.values_table(res))
    print(T.comparison_table(res))
    print(f"wrote {path} and {png} in {res.seconds:.0f} s")
    if res.interrupted:
        print(
            f"jaxplan: interrupted; the best values so far (step {res.best_step}) are in {path}",
            file=sys.stderr,
        )
        return 130
    return 0


def _cmd_sensitivity(args) -> int:
    from pathlib import Path

    from . import enable_x64

    enable_x64()
    _cache(args)
    from . import sensitivity as S
    from .tune import TuneError

    camp = _load_campaign(args.campaign)
    g = _grid_index(camp, args.grid)
    if args.scenarios is not None and not 2 <= args.scenarios <= 100_000:
        raise UserError(f"--scenarios: must be in 2..100000 (an interval needs two), got {args.scenarios}")
    try:
        keys = S.check_wrt(camp, list(args.wrt), g)
    except TuneError as e:
        raise UserError(str(e)) from None
    n = args.scenarios or min(camp.scenarios, 200)
    print(
        f"jaxplan {__version__}: derivatives of campaign '{camp.name}' (grid point {g}) over {n} scenarios "
        f"with respect to {', '.join(keys)}; compiling",
        file=sys.stderr,
    )
    t0 = time.perf_counter()
    res = S.sensitivity(camp, keys, n, g)
    print(S.table(res, camp, g))
    png = S.plot(res, camp, Path(args.plots or Path(camp.output).parent) / "sensitivity.png", g)
    print(f"figure: {png} ({time.perf_counter() - t0:.0f} s)")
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
    p = sub.add_parser("plan", help="plan one capture scenario, print its summary and draw its figures")
    p.add_argument("scenario", help="scenario YAML file (an empty file is the built-in default)")
    p.add_argument("--seed", type=int, default=0, help="seed of the planner's sampling")
    p.add_argument("--plot", metavar="DIR", help="write the figures (PNG) to DIR")
    p.add_argument("--no-cache", action="store_true", help="do not use the persistent compilation cache")
    p.set_defaults(func=_cmd_plan)
    w = sub.add_parser("sweep", help="run a campaign (grid x random scenarios) into an HDF5 results file")
    w.add_argument("campaign", help="campaign YAML file")
    w.add_argument("-o", "--output", metavar="OUT.h5", help="results file (default: the campaign's 'output')")
    w.add_argument("--chunk", type=int, help="scenarios written per chunk (default: the campaign's 'batch')")
    w.add_argument("--resume", action="store_true", help="finish an interrupted results file")
    w.add_argument("--force", action="store_true", help="overwrite an existing results file")
    w.add_argument("--executor", choices=["local", "dask"], default="local", help="where chunks run")
    w.add_argument("--scheduler", metavar="ADDRESS", help="Dask scheduler address (with --executor dask)")
    w.add_argument(
        "--no-cache",
        action="store_true",
        help="do not use the persistent compilation cache "
        "(default: on, in $JAXPLAN_CACHE_DIR or ~/.cache/jaxplan/xla)",
    )
    w.set_defaults(func=_cmd_sweep)
    r = sub.add_parser("report", help="print the summary table of a results file and draw its figures")
    r.add_argument("results", help="results file (HDF5) written by 'jaxplan sweep'")
    r.add_argument("--plots", metavar="DIR", help="write the figures (PNG) to DIR")
    r.add_argument(
        "--compare",
        metavar="B.h5",
        help="compare with another results file: success difference, and McNemar's test when paired",
    )
    r.add_argument(
        "--demonstrate",
        metavar="RATE",
        type=float,
        default=0.01,
        help="the serious-failure rate to demonstrate (default 0.01): scenarios still needed",
    )
    r.add_argument("--confidence", type=float, default=0.95, help="confidence of the bound (default 0.95)")
    r.set_defaults(func=_cmd_report)
    t = sub.add_parser("tune", help="tune planner/guidance numbers for capture success (ES + optax adam)")
    t.add_argument("campaign", help="campaign YAML file (its dispersions; its own rows are the held-out set)")
    t.add_argument("--keys", nargs="+", required=True, metavar="KEY", help="scalar traced keys to tune")
    t.add_argument("-o", "--output", required=True, metavar="TUNED.yaml", help="the tuned scenario file")
    t.add_argument("--steps", type=int, default=20, help="optimiser steps (default 20)")
    t.add_argument("--train", type=int, default=200, help="training scenarios (default 200)")
    t.add_argument(
        "--holdout",
        type=int,
        help="held-out scenarios: the campaign's rows 0..M-1 (default: its scenarios, <= 1000)",
    )
    t.add_argument("--pairs", type=int, default=8, help="antithetic direction pairs per step (default 8)")
    t.add_argument(
        "--sigma", type=float, default=0.2, help="ES perturbation scale in log space (default 0.2)"
    )
    t.add_argument("--lr", type=float, default=0.1, help="adam learning rate in log space (default 0.1)")
    t.add_argument("--eval-every", type=int, default=5, help="held-out evaluation every K steps (default 5)")
    t.add_argument("--grid", type=int, default=0, help="grid point to tune (default 0)")
    t.add_argument("--plots", metavar="DIR", help="where tune.png goes (default: beside TUNED.yaml)")
    t.add_argument("--force", action="store_true", help="overwrite an existing TUNED.yaml")
    t.add_argument("--no-cache", action="store_true", help="do not use the persistent compilation cache")
    t.set_defaults(func=_cmd_tune)
    z = sub.add_parser("sensitivity", help="derivatives of the campaign's continuous metrics (jax.jacfwd)")
    z.add_argument("campaign", help="campaign YAML file")
    z.add_argument("--wrt", nargs="+", required=True, metavar="KEY", help="traced keys to differentiate by")
    z.add_argument("--scenarios", type=int, help="scenarios (rows 0..N-1; default: the campaign's, <= 200)")
    z.add_argument("--grid", type=int, default=0, help="grid point (default 0)")
    z.add_argument(
        "--plots", metavar="DIR", help="where sensitivity.png goes (default: beside the campaign output)"
    )
    z.add_argument("--no-cache", action="store_true", help="do not use the persistent compilation cache")
    z.set_defaults(func=_cmd_sensitivity)
    v = sub.add_parser("validate", help="check a scenario or campaign file without running it")
    v.add_argument("file", help="scenario or campaign YAML file")
    v.set_defaults(func=_cmd_validate)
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
    except BrokenPipeError:  # `jaxplan ... | head`: the reader left; not an error of ours
        import os

        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0


def entry() -> None:
    # The console script and ``python -m jaxplan``: XLA's two spurious
    # warm-start lines are filtered out of stderr (``_stderr``, issue 15).
    from ._stderr import install

    install()
    sys.exit(main())
