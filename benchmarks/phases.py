"""Where a scenario's time goes (issue 24): milliseconds per scenario of each
phase of ``planner.plan``, for one batch of a campaign's scenarios on one
device (XLA's intra-op threads on every core, as ``benchmarks/bench.py``).

    python benchmarks/phases.py                       # campaigns/bench.yaml, batch 100
    python benchmarks/phases.py --reps 7 --json benchmarks/phases-cpu2.json

How it measures. Each phase is compiled **on its own** (``jit`` of its
``vmap`` over the batch) and fed the outputs that the phases before it
produced for the same scenarios, so every phase runs on real inputs: the
tumble, one guidance pass, the first pass that stops at the arrival, the
station choice, the whole timeline (the tumble, both passes and the
station), the capture-state candidates,
one ``refine_capture``, one NOISBPP step split into its parts (the aim and
the sampling box, the draws, the configuration cloud and its costs and
reachability, the velocity cloud), the whole approach (N_int − 1 steps and
the refinements), the checks and the outcome. The whole planner program is
timed beside them; the sum of its phases, each counted as often as a
scenario runs it, is compared with it (a phase compiled alone is not fused
with its neighbours, so the two need not agree exactly). Times are medians
over ``--reps`` runs after a warm-up call; compilation is excluded.

``--profile TEXT`` also traces the phases whose name contains TEXT (and
``whole`` the whole program) with ``jax.profiler`` and prints their
costliest XLA thunks by self time (a thunk's time less that of the thunks
inside it, e.g. a loop's body), each with the operation its HLO metadata
names: what found the fusions and batched dots of issue 24's fourth
session.

    python benchmarks/phases.py --profile "configuration cloud"
"""

from __future__ import annotations

import argparse
import json
import platform
import statistics
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _time(fn, args, reps):
    import jax

    jax.block_until_ready(fn(*args))  # compile and warm up
    ts = []
    for _ in range(reps):
        t0 = time.perf_counter()
        jax.block_until_ready(fn(*args))
        ts.append(time.perf_counter() - t0)
    return statistics.median(ts)


def profile(fn, args, top: int = 25, calls: int = 3) -> None:
    """Print the ``top`` XLA thunks of ``fn(*args)`` by self time, ms per call.

    ``fn`` is lowered and compiled once more here for its HLO's op names (a
    phase's compile again, a benchmark tool's cost). The profiler keeps a
    bounded number of events: for the whole program (``--profile whole``)
    the loop bodies' thunks are cut short, so their counts and times there
    are lower bounds; profile a phase for exact ones."""
    import collections
    import gzip
    import re
    import tempfile

    import jax

    hlo = fn.lower(*args).compile().as_text()
    op = dict(re.findall(r'%(\S+) = [^\n]*?op_name="([^"]*)"', hlo))
    jax.block_until_ready(fn(*args))
    with tempfile.TemporaryDirectory() as d:
        with jax.profiler.trace(d, create_perfetto_trace=True):
            for _ in range(calls):
                jax.block_until_ready(fn(*args))
        trace = json.load(gzip.open(next(Path(d).rglob("*perfetto_trace.json.gz"))))
    events = trace["traceEvents"] if isinstance(trace, dict) else trace
    xs = sorted(
        (e for e in events if e.get("ph") == "X"), key=lambda e: (e["pid"], e["tid"], e["ts"], -e["dur"])
    )
    own, count, stack = collections.Counter(), collections.Counter(), []
    for e in xs:  # self time: less the events nested inside it on its thread
        where = (e["pid"], e["tid"])
        while stack and (stack[-1][0] != where or stack[-1][1]["ts"] + stack[-1][1]["dur"] <= e["ts"]):
            stack.pop()
        if stack:
            own[stack[-1][1]["name"]] -= e["dur"]
        own[e["name"]] += e["dur"]
        count[e["name"]] += 1
        stack.append((where, e))
    thunks = [(n, t) for n, t in own.most_common() if n in op or re.match(r"^[a-z][\w.-]*$", n)]
    for n, t in thunks[:top]:
        per_call = f"{t / calls / 1e3:8.3f} ms/call  x{count[n] // calls:<5d}"
        print(f"      {per_call} {n[:36]:36s} {op.get(n, '')[-70:]}")


def scenario_inputs(camp, gp, sid):
    """``(PlanParams, planner key)`` of scenario ``sid`` of grid point ``gp``
    (generation 0), drawn as the campaign program draws it; jit/vmap-able."""
    import jax.numpy as jnp

    from jaxplan import program

    p, key, _ = program.scenario_params(camp, gp, sid, jnp.asarray(0, jnp.int32))
    return p, key


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--campaign", default=str(ROOT / "campaigns" / "bench.yaml"))
    ap.add_argument("--batch", type=int, default=100)
    ap.add_argument("--reps", type=int, default=5)
    ap.add_argument("--json", default=None)
    ap.add_argument(
        "--sizes",
        action="store_true",
        help="instead of timing: each phase's lower and compile seconds, StableHLO and optimised HLO sizes",
    )
    ap.add_argument(
        "--profile", default=None, metavar="TEXT", help="trace the phases whose name contains TEXT"
    )
    a = ap.parse_args(argv)

    import jaxplan

    jaxplan.enable_x64()
    import jax
    import jax.numpy as jnp

    from jaxplan import attitude, guidance, planner, program
    from jaxplan.campaign import load_campaign
    from jaxplan.planner import capture, checks, horizon, noisbpp, outcome, params, sampling

    camp = load_campaign(a.campaign)
    gp = camp.grid()[0]
    # As the campaign program (a tree before the shared gain table has no such switch).
    static = getattr(program, "shared_gain", lambda st, c: st)(program.static_of(gp), camp)
    B = a.batch
    n_total = static.grid.n_steps

    def inputs(sid):
        p_check, key = scenario_inputs(camp, gp, sid)
        b_min, b_max = params.branch_limits(p_check)
        p = p_check._replace(arm=p_check.arm._replace(q_min=b_min, q_max=b_max))
        return p_check, p, key

    p_check, p, keys = jax.jit(jax.vmap(inputs))(jnp.arange(B, dtype=jnp.int32))

    def split(args):
        """``(args, in_axes)`` with every leaf whose rows are all equal passed
        once, unbatched, as the campaign program sees the keys it does not
        disperse (the orbit's n: its shared gain table is then computed
        once per batch, as in the program)."""
        import numpy as np

        leaves, tree = jax.tree.flatten(args)
        out, axes = [], []
        for x in leaves:
            x = jnp.asarray(x)
            key = jax.dtypes.issubdtype(x.dtype, jax.dtypes.prng_key)  # a typed key: never the same
            same = (
                not key
                and x.ndim >= 1
                and x.shape[0] == B
                and bool(np.all(np.asarray(x) == np.asarray(x)[:1]))
            )
            out.append(x[0] if same else x)
            axes.append(None if same else 0)
        return jax.tree.unflatten(tree, out), jax.tree.unflatten(tree, axes)

    rows = []  # (phase, seconds per batch, times per scenario)

    def run(name, f, args, times=1):
        args, axes = split(args)
        fn = jax.jit(jax.vmap(f, in_axes=axes))
        if a.sizes:
            t0 = time.perf_counter()
            lo = fn.lower(*args)
            t1 = time.perf_counter()
            c = lo.compile()
            t2 = time.perf_counter()
            mb_in, mb_out = len(lo.as_text()) / 1e6, len(c.as_text()) / 1e6
            print(
                f"  {name:<50} lower {t1 - t0:6.2f} s  compile {t2 - t1:6.2f} s  "
                f"StableHLO {mb_in:5.2f} MB  optimised HLO {mb_out:5.2f} MB",
                flush=True,
            )
            return c(*args)
        sec = _time(fn, args, a.reps)
        rows.append((name, sec, times))
        print(f"  {name:<50} {1e3 * sec / B:8.3f} ms/scenario  x{times}", flush=True)
        if a.profile and a.profile in name:
            profile(fn, args)
        return fn(*args)

    print(
        f"{camp.name}: batch {B}, N_S = {static.n_samples}, N_int = {static.n_int}, {n_total} guidance steps"
    )
    tq, tw = run(
        "tumble (attitude.propagate)",
        lambda p: attitude.propagate(p.inertia, p.tq0, p.omega0, p.guidance.dt, n_total),
        (p,),
    )
    # The facing station's first pass stops at the arrival (``guidance.arrival_row``,
    # issue 24); a tree without it flies both passes over the whole horizon.
    first = hasattr(guidance, "arrival_row")
    gres0 = run(
        "guidance pass (guidance.simulate)",
        lambda p: guidance.simulate(p.guidance, static.grid),
        (p,),
        1 if first else 2,
    )
    if first:
        arrival = lambda p: guidance.arrival_row(p.guidance, static.grid)  # noqa: E731
        run("arrival pass (guidance.arrival_row)", arrival, (p,))

    def station(p, tq, i_arr):
        m = jnp.minimum(
            jnp.maximum(jnp.round(p.dt_int / p.guidance.dt).astype(jnp.int32), 1), static.max_steps_int
        )
        return horizon.facing_station(p, static, tq, jnp.minimum(i_arr, n_total), m)

    run("station choice (select_station)", station, (p, tq, gres0.i_arrival))
    tl = run("timeline, whole (tumble, 2 passes, station)", lambda p: horizon.timeline(p, static), (p,), 0)
    cap = run(
        "capture-state candidates (capture_state)",
        lambda p, tl: capture.capture_state(p, static, tl),
        (p, tl),
    )

    def idx_of(cap, tl):
        i_start = cap.i_f - static.n_int * tl.m
        return i_start + tl.m * jnp.arange(static.n_int + 1, dtype=jnp.int32)

    idx = jax.vmap(idx_of)(cap, tl)
    cap_a, hist = run(
        "approach, whole (N_int-1 steps, refinements)",
        lambda p, tl, cap, idx, key: noisbpp.approach(p, static, tl, cap, idx, key),
        (p, tl, cap, idx, keys),
        0,
    )
    k = static.n_int // 2
    q_c, qd_c = hist[0][:, k - 2], hist[1][:, k - 2]  # the waypoint step k starts from
    n_refine = max(1, min(noisbpp.N_BLOCKS, static.n_int - 1)) - 1
    run(
        "refine_capture (one)",
        lambda p, tl, cap, q, qd: capture.refine_capture(p, static, tl, cap, q, qd, jnp.asarray(k - 1.0)),
        (p, tl, cap, q_c, qd_c),
        n_refine,
    )
    n_steps = static.n_int - 1
    n_s = static.n_samples
    n_g = n_s // 2 if static.sampling == "guided" else 0
    N = p.q0.shape[-1]
    kk = jnp.asarray(float(k))

    def aim_box(p, tl, cap, q, qd, i_k):
        T = tl.dt_int
        aim = noisbpp.step_aim(p, static, tl, cap, kk, i_k)
        return aim, noisbpp.config_box(p, n_g, cap, q, qd, T, (static.n_int - kk) * T)

    i_k = idx[:, k]
    aim, box = run("  step: aim and sampling box", aim_box, (p, tl, cap, q_c, qd_c, i_k), n_steps)
    step_keys = jax.vmap(lambda key: jax.random.split(key, n_steps)[k - 1])(keys)
    u = run(
        "  step: draws (step_draws)",
        lambda key: sampling.step_draws(key, n_s, n_g, N, q_c.dtype),
        (step_keys,),
        n_steps,
    )
    q_k = run(  # only the chosen configuration out: the cloud is not written back
        "  step: configuration cloud (costs, reachability)",
        lambda p, tl, q, qd, aim, box, u: noisbpp.choose_configuration(
            p, n_g, q, qd, tl.dt_int, aim, box, u, static.cloud_f32
        )[0],
        (p, tl, q_c, qd_c, aim, box, u),
        n_steps,
    )
    run(
        "  step: velocity cloud (costs, reachability)",
        lambda p, tl, q, qd, q_k, aim, box, u: noisbpp.choose_velocity(
            p, n_g, q, qd, q_k, tl.dt_int, aim, box, u
        ),
        (p, tl, q_c, qd_c, q_k, aim, box, u),
        n_steps,
    )
    run(
        "  step, whole (noisbpp_step)",
        lambda p, tl, cap, q, qd, i_k, key: noisbpp.noisbpp_step(p, static, tl, cap, (q, qd), (kk, i_k, key)),
        (p, tl, cap, q_c, qd_c, i_k, step_keys),
        0,
    )

    def ways(p, cap, hist):
        q_way = jnp.concatenate([p.q0[None], hist[0], cap.q[None]])
        qd_way = jnp.concatenate([jnp.zeros_like(p.q0)[None], hist[1], cap.qd[None]])
        return q_way, qd_way, params.profile_cap(p)

    q_way, qd_way, qd_cap = jax.vmap(ways)(p, cap_a, hist)
    chk = run(
        "checks (check_trajectory)",
        lambda pc, tl, idx, qw, qdw, qc: checks.check_trajectory(pc, static, tl, idx, qw, qdw, qc),
        (p_check, tl, idx, q_way, qd_way, qd_cap),
    )
    run(
        "outcome (assemble)",
        lambda p, tl, cap, chk, idx, qw, qdw, qc: outcome.assemble(p, tl, cap, chk, idx, qw, qdw, qc),
        (p, tl, cap_a, chk, idx, q_way, qd_way, qd_cap),
    )
    if a.sizes:
        return
    (p_whole, keys), axes = split((p_check, keys))
    plan = jax.jit(jax.vmap(planner.plan, in_axes=(*axes, None)), static_argnums=2)
    whole = _time(plan, (p_whole, keys, static), a.reps)
    if a.profile == "whole":
        profile(lambda p_whole, keys: plan(p_whole, keys, static), (p_whole, keys))
    counted = sum(sec * t for _, sec, t in rows)
    print(f"  {'planner.plan, whole program':<50} {1e3 * whole / B:8.3f} ms/scenario")
    print(f"  {'sum of the phases, each x its count':<50} {1e3 * counted / B:8.3f} ms/scenario")
    print(f"\nshare of the whole program ({1e3 * whole / B:.3f} ms/scenario = {B / whole:.0f} scenarios/s):")
    for name, sec, t in rows:
        if t:
            print(f"  {name:<50} {100 * sec * t / whole:6.1f}%")
    out = {
        "campaign": str(a.campaign),
        "batch": B,
        "reps": a.reps,
        "machine": platform.processor() or platform.machine(),
        "phases": [{"phase": n, "ms_per_scenario": 1e3 * sec / B, "per_scenario": t} for n, sec, t in rows],
        "whole_ms_per_scenario": 1e3 * whole / B,
        "sum_ms_per_scenario": 1e3 * counted / B,
    }
    if a.json:
        Path(a.json).write_text(json.dumps(out, indent=2) + "\n")


if __name__ == "__main__":
    main()
