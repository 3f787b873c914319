"""Would the probe's paths capture? (issue 23) For each of the first
scenarios of a free-floating campaign: the free-flying plan's capture
configuration, then ``floating_optimal.probe``'s path from θ(t_start) to it
(by default the boresight's angle to the target as the base turns and
translates, the rate limits over the arm phase, the end configuration free
to reach the grasp frame on the base as the path moves it), sampled at the
waypoints (θ and θ̇ = dθ/ds / T), then what the planner does with any of its
plans in this mode: closed on its own floated base (``planner.closed``:
the capture state re-solved from the last waypoint), floated again along
the flown trajectory and judged there, every check on (eqs. 1–8, the
clearances, the FoV on the floated base): the ``Outcome``'s success and
failure modes. By default the probe knows no clearances; ``--clear-weight W
--clear-every K`` penalise the arm's clearances (capsules against the
target's sphere and the base's cube, the planner's geometry) below
``--clear-margin`` at every K-th of the probe's 300 path points, and
``--tilt-cap DEG`` the probe's angle above DEG; ``--rate-weight W`` the
capture's joint rates at the path's end (the generalised Jacobian on the
base the path turns) above 0.9 of their limits. ``--close-passes N``: the
closing's passes (``planner.FF_CLOSE``, 3) set to N for the run;
``--newton N``: N Newton steps a closing pass (``planner.FF_NEWTON``, the
capture configuration for the base floated along the last segment to it,
``planner.floated_newton``).
``--starts K``: K random starts of the probe (the first the one-start
run's), each closed and judged by the planner's checks; flown is the
captured one of the smallest probe angle, else the one of the fewest
serious failure modes, then of the smallest probe angle (the planner's
own checks on the floated base, nothing it could not compute before
flying). ``--path warm``: the first start from the resolved-rate path
(``floating_resolved``), the probe's coefficients fitted to it by least
squares; ``--path variants``: every start from a resolved path of its own
(``VARIANTS``); ``--path resolved``: that path flown as it is. ``--first I``:
rows I to I + n − 1; ``--rows I,J,…``: those rows. ``--check``: every capture
flown again through ``floating_check``'s independent check (the base by
Pinocchio's forward dynamics integrated by scipy, the end-effector by
``numpy_ref``, the grasp point by scipy). A prototype of a planner,
not one: each row runs the probe's optimisation on its own (tens of
seconds a row).

    python benchmarks/floating_shaped.py campaigns/envisat-free-floating.yaml --n 16 \\
        --json benchmarks/floating-shaped-envisat-cpu2.json
    python benchmarks/floating_shaped.py campaigns/envisat-free-floating.yaml --n 16 \\
        --clear-weight 100 --clear-every 4 --json benchmarks/floating-shaped-clear-envisat-cpu2.json
    python benchmarks/floating_shaped.py campaigns/envisat-free-floating.yaml --n 16 \\
        --clear-weight 100 --clear-every 4 --rate-weight 10 \\
        --json benchmarks/floating-shaped-rates-envisat-cpu2.json
    python benchmarks/floating_shaped.py campaigns/envisat-free-floating.yaml --n 16 \\
        --clear-weight 100 --clear-every 4 --rate-weight 10 --starts 4 --check \\
        --json benchmarks/floating-shaped-starts4-envisat-cpu2.json
    python benchmarks/floating_shaped.py campaigns/envisat-free-floating.yaml --n 16 \\
        --clear-weight 100 --clear-every 4 --rate-weight 10 --path warm --check \\
        --json benchmarks/floating-shaped-warm-envisat-cpu2.json
    python benchmarks/floating_shaped.py campaigns/envisat-free-floating.yaml --n 32 \\
        --clear-weight 100 --clear-every 4 --rate-weight 10 --path variants --starts 4 --newton 3 \\
        --check --json benchmarks/floating-shaped-newton-envisat-cpu2.json
"""

from __future__ import annotations

import argparse
import json
import time
from types import SimpleNamespace

import jaxplan

jaxplan.enable_x64()

import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402
from floating_optimal import path_basis, probe, shaped_path  # noqa: E402
from floating_resolved import SIGHT_ON, STANDOFF, resolved_path, timed  # noqa: E402

from jaxplan import dynamics, kinematics, planner  # noqa: E402
from jaxplan.campaign import load_campaign  # noqa: E402
from jaxplan.planner import floating, horizon  # noqa: E402
from jaxplan.planner.capture import floating_capture_system  # noqa: E402
from jaxplan.planner.outcome import assemble  # noqa: E402
from jaxplan.planner.params import plan_limits, profile_cap  # noqa: E402
from jaxplan.program import scenario_params, static_of  # noqa: E402

# ``--path variants``: the resolved paths that start the probe, (standoff m,
# sight bound of the FoV margin) per start, chosen before any run: the
# default, a farther aim, a tighter sight bound, a nearer aim between.
VARIANTS = [(STANDOFF, SIGHT_ON), (3.5, SIGHT_ON), (STANDOFF, 0.5), (1.0, 0.65)]


def flown(p, key, static, a):
    """The Outcome of the probe's path for one scenario, flown free-floating."""
    p_check = p
    b_min, b_max = planner.branch_limits(p)
    p = p._replace(arm=p.arm._replace(q_min=b_min, q_max=b_max))
    tl = planner.timeline(p, static)
    cap = planner.capture_state(p, static, tl)
    idx = cap.i_f - static.n_int * tl.m + tl.m * jnp.arange(static.n_int + 1, dtype=jnp.int32)
    cap, hist = planner.approach(p, static, tl, cap, idx, key)  # the free-flying plan

    def C6(q):
        Hb, Hbm = dynamics.momentum_matrices(p.arm, p.base_mass, p.base_inertia, q)
        return -jnp.linalg.solve(Hb, Hbm)

    T = (idx[-1] - idx[0]).astype(p.q0.dtype) * p.guidance.dt
    d = jnp.linalg.norm(horizon.base_at(tl, idx[0])[0][:3, 3])

    def clear(T_b, q):
        """The clearances of the arm's capsules at q on a base at T_b, every
        one (the target's sphere against each link axis, the base's cube
        against 4 points a link beyond the first two: ``clearance``'s
        geometry) as one array, for a smooth penalty: the planner's
        ``clearances_of_q_soa`` takes the least through chains of minima,
        which under the probe's gradient steps XLA did not compile in 15
        minutes."""
        frames, T_ee = kinematics.link_frames(p.arm, T_b, q)
        pts = jnp.concatenate([frames[:, :3, 3], T_ee[None, :3, 3]])
        a, ab = pts[:-1], pts[1:] - pts[:-1]
        den = jnp.sum(ab * ab, 1)
        link = den > 1e-12  # a zero-length link (DH d = a = 0): its start point, with finite gradients
        t = jnp.where(link, jnp.clip(-jnp.sum(a * ab, 1) / jnp.where(link, den, 1.0), 0.0, 1.0), 0.0)
        d_t = jnp.sqrt(jnp.sum((a + t[:, None] * ab) ** 2, 1) + 1e-18) - p.body_radius - p.link_radius
        pb = (pts[2:] - T_b[:3, 3]) @ T_b[:3, :3]  # base axes
        s4 = jnp.array([0.0, 0.25, 0.5, 0.75], q.dtype)
        box = (pb[:-1, None] + s4[None, :, None] * (pb[1:] - pb[:-1])[:, None]).reshape(-1, 3)
        e = jnp.abs(jnp.concatenate([box, pb[-1:]])) - p.base_half
        out = jnp.sqrt(jnp.sum(jax.nn.relu(e) ** 2, 1) + 1e-18)
        d_b = out + jnp.minimum(jnp.max(e, 1), 0.0) - p.link_radius
        return jnp.concatenate([d_t, d_b])

    R0 = horizon.base_at(tl, idx[0])[0][:3, :3]  # the start frame -> LVLH
    gr = horizon.grasp_at(p, tl, cap.i_f)
    v_cap = plan_limits(p)[0]

    def end_rates(A, r, q):
        """The capture's largest joint rate over its limit at q on the base
        at (A, r) (start frame), through the generalised Jacobian with the
        momentum the probe assumes (none): the minimum-norm rates."""
        Tb = (
            jnp.eye(4, dtype=q.dtype)
            .at[:3, :3]
            .set(R0 @ A)
            .at[:3, 3]
            .set(R0 @ (r - jnp.array([d, 0.0, 0.0])))
        )
        J = kinematics.jacobian(p.arm, Tb, q)
        z = jnp.zeros(6, q.dtype)
        Js, rhs = floating_capture_system(p, J, Tb, z, q, jnp.concatenate([gr.v, gr.omega]))
        qd = Js.T @ jnp.linalg.solve(Js @ Js.T, rhs)
        return jnp.max(jnp.abs(qd) / v_cap)

    rates = end_rates if a.rate_weight > 0 else None
    sv = jnp.arange(1, static.n_int, dtype=p.q0.dtype) / static.n_int
    cap0, hist0, tl0 = cap, hist, tl

    def resolved_points(variant=(STANDOFF, SIGHT_ON)):
        """The resolved-rate path (``floating_resolved``) to the free-flying
        plan's capture configuration's grasp frame on the start base (the
        probe's goal): its points and figures. ``variant``: its standoff (m)
        and sight bound (of the FoV margin)."""
        eye = jnp.eye(4, dtype=p.q0.dtype)
        Tf = kinematics.forward(p.arm, eye, cap0.q)
        margin = 0.5 * p.fov - jnp.arcsin(jnp.minimum(p.target_radius / d, 1.0))
        qs, _, _, f = resolved_path(
            p.q0,
            Tf,
            C6,
            p.arm,
            d,
            p.target_radius,
            margin,
            clear,
            p.arm.q_min,
            p.arm.q_max,
            v_cap,
            T,
            cap0.q,
            standoff=variant[0],
            sight_on=variant[1],
        )
        return qs, f

    def resolved():
        """``--path resolved``: the resolved-rate path, flown as it is."""
        qs, f = resolved_points()
        q_int, qd_int = timed(qs, v_cap, T, sv, 0.5 * T / static.n_int)
        nan = jnp.full((), jnp.nan, p.q0.dtype)
        figs = (nan, f[0], nan, f[1], f[3] / T, nan, f[2], nan)  # the probe's figures' places
        return (q_int, qd_int) + tuple(hist0[2:]), cap0._replace(q=qs[-1]), figs

    def warm_coefficients(variant=(STANDOFF, SIGHT_ON)):
        """``--path warm``: the probe's coefficients (``shaped_path``'s modes
        and end offset) fitted by least squares to the resolved-rate path
        (sampled at 201 instants of the arm phase), for the first start to
        begin from a path that keeps the target in view instead of a random
        one; ``--path variants``: every start from one, each of its own
        ``VARIANTS`` row."""
        qs, _ = resolved_points(variant)
        sg = jnp.linspace(0.0, 1.0, 201, dtype=p.q0.dtype)
        q_t = timed(qs, v_cap, T, sg, 1e-9 * T)[0]
        basis, blend = path_basis(sg, a)
        D = jnp.concatenate([basis, blend[:, None]], 1)
        return jnp.linalg.lstsq(D, q_t - p.q0 - blend[:, None] * (cap0.q - p.q0))[0]

    warm = getattr(a, "path", "probe") == "warm"
    c_warm = warm_coefficients() if warm else None

    def fly(k, first=True, variant=(STANDOFF, SIGHT_ON)):
        """One start of the probe, closed and judged: (Outcome, probe figures)."""
        if getattr(a, "path", "probe") == "resolved":
            hist, cap, figs = resolved()
            res = figs + (None,)
        else:
            c_init = None
            if warm:  # the first start from the resolved path, the others as drawn
                c_r = 0.1 * jax.random.normal(k, (a.harmonics, p.q0.shape[0]), p.q0.dtype)
                c_r = jnp.concatenate([c_r, jnp.zeros_like(c_r[:1])])
                c_init = jnp.where(first, c_warm, c_r)
            if getattr(a, "path", "probe") == "variants":  # every start from its own resolved path
                c_init = warm_coefficients(variant)
            res = probe(
                lambda q: C6(q)[3:],
                p.q0,
                cap0.q,
                k,
                a,
                p.arm,
                T,
                C6,
                d,
                p.target_radius,
                clear,
                rates,
                c_init=c_init,
            )
            c = res[-1]

            def path(s):
                return shaped_path(p.q0, cap0.q, c, s, a)

            q_int, dq_ds = jax.jvp(path, (sv,), (jnp.ones_like(sv),))
            hist = (q_int, dq_ds / T) + tuple(hist0[2:])
            cap = cap0._replace(q=path(jnp.ones((1,), p.q0.dtype))[0])
        cap, hist, miss, _, _ = planner.closed(p, static, tl0, idx, cap, hist)
        qd_cap = profile_cap(p)
        q_way, qd_way = planner.waypoints(p, cap, hist)
        tl = floating.drifted(p, static, tl0, idx, q_way, qd_way, qd_cap)
        chk = planner.check_trajectory(p_check, static, tl, idx, q_way, qd_way, qd_cap)
        out = assemble(p, tl, cap, chk, idx, q_way, qd_way, qd_cap, static.dynamics, static.jerk)
        return out, res[:8]

    starts = getattr(a, "starts", 1)
    if starts == 1:
        return fly(key)
    # Several starts of the probe (``--starts K``), each closed and judged by
    # the planner's own checks (the first start is the one-start probe's);
    # flown is the captured one of the smallest probe angle, else the one
    # with the fewest serious failure modes, then the smallest probe angle.
    # The other starts' keys come from a folded key, not from ``key``, whose
    # own draws the first start uses.
    extra = jax.random.split(jax.random.fold_in(key, 1), starts - 1)
    keys = jnp.concatenate([key[None], extra])
    var = jnp.asarray(VARIANTS * (1 + (starts - 1) // len(VARIANTS)), p.q0.dtype)[:starts]
    outs, figs = jax.vmap(fly)(keys, jnp.arange(starts) == 0, (var[:, 0], var[:, 1]))
    bits = (outs.failures & planner.SERIOUS).astype(jnp.uint32)
    n_modes = jax.lax.population_count(bits).astype(p.q0.dtype)
    score = jnp.where(outs.success, 0.0, 1e3 + n_modes * 10.0) + figs[1]
    score = jnp.where(jnp.isfinite(score), score, jnp.inf)  # a diverged start is never flown
    i = jnp.argmin(score)
    pick = lambda x: x[i]  # noqa: E731
    return jax.tree_util.tree_map(pick, outs), jax.tree_util.tree_map(pick, figs)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("campaign")
    ap.add_argument("--n", type=int, default=16)
    ap.add_argument("--first", type=int, default=0, help="the first row (scenario id)")
    ap.add_argument("--objective", choices=("tilt", "fov"), default="fov")
    ap.add_argument("--harmonics", type=int, default=6)
    ap.add_argument("--iters", type=int, default=600)
    ap.add_argument("--lr", type=float, default=0.02)
    ap.add_argument("--close-weight", type=float, default=10.0)
    ap.add_argument("--clear-weight", type=float, default=0.0, help="the probe's clearance penalty (0: none)")
    ap.add_argument("--clear-margin", type=float, default=0.05, help="the clearance it asks for, m")
    ap.add_argument("--tilt-cap", type=float, default=0.0, help="deg: probe angle cap (0: none)")
    ap.add_argument("--clear-every", type=int, default=12, help="penalise every k-th path point")
    ap.add_argument(
        "--rate-weight", type=float, default=0.0, help="the end's capture rates penalty (0: none)"
    )
    ap.add_argument(
        "--path",
        choices=("probe", "resolved", "warm", "variants"),
        default="probe",
        help="the probe's optimised path, the resolved-rate one (floating_resolved), the probe from it "
        "(first start), or every start from one of VARIANTS",
    )
    ap.add_argument("--starts", type=int, default=1, help="random starts of the probe, the best flown")
    ap.add_argument("--close-passes", type=int, help="planner.FF_CLOSE for this run (default: the planner's)")
    ap.add_argument("--newton", type=int, help="planner.FF_NEWTON for this run (default: the planner's)")
    ap.add_argument("--rows", help="comma-separated scenario ids instead of --first/--n")
    ap.add_argument(
        "--check",
        action="store_true",
        help="fly each capture again through floating_check's Pinocchio + scipy check",
    )
    ap.add_argument("--json")
    args = ap.parse_args()
    if args.close_passes is not None:  # read by planner.closed when it is traced
        planner.FF_CLOSE = args.close_passes
    if args.newton is not None:  # read by planner.closed when it is traced
        planner.FF_NEWTON = args.newton
    camp = load_campaign(args.campaign)
    gp = camp.grid()[0]
    s = gp.scenario
    static = static_of(gp)
    assert static.free_floating, "a free-floating campaign (chaser.mode: free-floating)"
    a = SimpleNamespace(
        objective=args.objective,
        harmonics=args.harmonics,
        iters=args.iters,
        lr=args.lr,
        close_weight=args.close_weight,
        clear_weight=args.clear_weight,
        clear_margin=args.clear_margin,
        clear_every=args.clear_every,
        tilt_cap=np.deg2rad(args.tilt_cap),
        rate_weight=args.rate_weight,
        starts=args.starts,
        path=args.path,
        rates=True,
        close=True,
        ramp=True,
        travel=10.0,
        qd_max=jnp.asarray(s.arm.qd_max),
        qdd_max=jnp.asarray(s.arm.qdd_max),
    )

    def one(sid):
        p, key, _ = scenario_params(camp, gp, sid)
        return flown(p, key, static, a)

    if args.check:  # the independent check of benchmarks/floating_check.py
        import truth_check
        from floating_check import independent_miss

        arm_np = truth_check.arm_of(s)
        tol = float(s.capture.tol_position)

    run = jax.jit(one)
    names = {bit: name for name, (bit, _) in planner.FAILURE_MODES.items()}
    rows = []
    ids = [int(x) for x in args.rows.split(",")] if args.rows else range(args.first, args.first + args.n)
    for i in ids:
        t = time.time()
        o, pr = run(jnp.asarray(i, jnp.int64))
        f = int(o.failures)
        modes = [names[b] for b in sorted(names) if f & b]
        row = {
            "row": i,
            "success": bool(o.success),
            "modes": modes,
            "fov_margin_deg": float(o.fov_margin_deg),
            "peak_base_drift_deg": float(o.peak_base_drift_deg),
            "pos_error": float(o.pos_error),
            "att_error_deg": float(o.att_error_deg),
            "peak_qd_frac": float(o.peak_qd_frac),
            "peak_qdd_frac": float(o.peak_qdd_frac),
            "probe_angle_deg": float(np.rad2deg(pr[1])),
            "probe_end_miss_m": float(pr[3]),
            "probe_clearance_m": float(pr[6]),
            "probe_capture_rate_frac": float(pr[7]),
            "probe_peak_rate_frac": float(pr[4]),
            "min_clearance_m": float(o.min_clearance),
            "vel_error": float(o.vel_error),
            "rate_error_deg_s": float(o.rate_error_deg_s),
        }
        if args.check and row["success"]:
            p_i, _, v = scenario_params(camp, gp, jnp.asarray(i, jnp.int64))
            keys = ("target.inertia", "target.q0", "target.omega0", "target.grasp_position")
            truth = {k: np.asarray(v[k], float) for k in keys}
            miss, turn = independent_miss(p_i, arm_np, truth, o)
            row["check_miss_m"], row["check_base_turn_deg"] = miss, turn
            print(f"{i}: independent check: miss {miss:.2e} m (claimed {row['pos_error']:.2e})", flush=True)
        rows.append(row)
        print(
            f"{i}: {'captured' if row['success'] else 'failed'} {' '.join(modes)}; FoV margin "
            f"{row['fov_margin_deg']:.2f} deg, drift {row['peak_base_drift_deg']:.1f} deg, miss "
            f"{row['pos_error']:.3f} m, att {row['att_error_deg']:.2f} deg, clearance "
            f"{row['min_clearance_m']:.3f} m, qd {row['peak_qd_frac']:.3f}, "
            f"probe {row['probe_angle_deg']:.2f} deg, clearance {row['probe_clearance_m']:.3f} m, "
            f"capture rates {row['probe_capture_rate_frac']:.2f} "
            f"({time.time() - t:.0f} s)",
            flush=True,
        )
    n_ok = sum(r["success"] for r in rows)
    counts: dict = {}
    for r in rows:
        for m in r["modes"]:
            counts[m] = counts.get(m, 0) + 1
    res = {"campaign": args.campaign, "args": vars(args), "captured": n_ok, "n": len(rows), "modes": counts}
    if args.check:
        checked = [r["check_miss_m"] for r in rows if "check_miss_m" in r]
        res["checked"] = len(checked)
        res["check_beyond_tolerance"] = int(sum(m > tol for m in checked))
        res["check_miss_max_m"] = max(checked) if checked else None
        print(
            f"independent check: {len(checked)} captures flown again, "
            f"{res['check_beyond_tolerance']} beyond {tol} m"
        )
    res["rows"] = rows
    print(f"captured free-floating: {n_ok} of {len(rows)}; modes {counts}")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(res, fh, indent=1)


if __name__ == "__main__":
    main()
