"""The planner's dynamics checks (issue 23, SPEC §2.5, §2.7): ``JOINT_TORQUE``
and ``BASE_REACTION`` on the whole joint trajectory, with the peaks as
metrics (``planner.dynamics_checks``); and the free-floating base's motion
along a planned trajectory (``dynamics.free_floating``) against Pinocchio's
forward dynamics integrated by scipy.

The reference is independent of the checks' own sampling: Pinocchio's RNEA
of the same system (a free-flyer base at rest, the arm's DH geometry and
inertias; ``test_dynamics._pinocchio``) at points spread over every
constant-θ̈ phase of every segment, right up to both ends of each phase,
where θ̈ and so τ jump. The checks evaluate the dynamics at a few points
per segment and at both sides of every switching instant; their peaks
must be those of the reference, and a limit just below a peak must trip
the bit."""

import jax
import jax.numpy as jnp
import numpy as np
import pinocchio as pin
import pytest
from scipy.integrate import solve_ivp
from test_dynamics import _pinocchio, _pinocchio_model

from jaxplan import attitude, dynamics, planner, profiles
from jaxplan.scenario import default_scenario, plan_inputs

jax.config.update("jax_enable_x64", True)

SCENARIO = default_scenario().replace(planner={"n_samples": 8, "n_int": 4, "dynamics_checks": True})


def _reference_peaks(p, o):
    """Peaks of |τ_i|/τ_MAX,i and of the base's hold force and torque over
    every phase of every segment of ``o``'s trajectory, by Pinocchio."""
    t_way, q_way, qd_way = (np.asarray(getattr(o, k)) for k in ("t_way", "q_way", "qd_way"))
    T = t_way[1] - t_way[0]
    seg = planner.trajectory_segments(jnp.asarray(q_way), jnp.asarray(qd_way), T, o.qd_cap)
    arm = {
        k: np.asarray(getattr(p.arm, k))
        for k in ("d", "a", "alpha", "theta_offset", "T_mount", "link_mass", "link_com", "link_inertia")
    }
    base = {"mass": float(p.base_mass), "inertia": np.asarray(p.base_inertia)}
    tau_pk, f_pk, n_pk = 0.0, 0.0, 0.0
    for k in range(len(t_way) - 1):
        cuts = np.concatenate([[0.0, T], np.asarray(seg.t1[k]), T - np.asarray(seg.t3[k])])
        cuts = np.unique(np.clip(cuts, 0.0, T))
        for lo, hi in zip(cuts[:-1], cuts[1:], strict=True):
            if hi - lo < 1e-12:
                continue
            # Inside the phase, up to 1e-9 of its ends: θ̈ is the phase's own.
            tau_loc = np.linspace(lo + 1e-9 * (hi - lo), hi - 1e-9 * (hi - lo), 12)
            q, qd, qdd = (np.asarray(x) for x in planner.joint_state(o, t_way[k] + jnp.asarray(tau_loc)))
            for j in range(len(tau_loc)):
                st = dict(q=q[j], qd=qd[j], qdd=qdd[j], twist=np.zeros(6), accel=np.zeros(6))
                r = _pinocchio(arm, base, st)
                tau_pk = max(tau_pk, float(np.max(np.abs(r["tau"]) / np.asarray(p.arm.tau_max))))
                f_pk = max(f_pk, float(np.max(np.abs(r["actuation"][:3]))))
                n_pk = max(n_pk, float(np.max(np.abs(r["actuation"][3:]))))
    return tau_pk, f_pk / float(p.base_force_max), n_pk / float(p.base_torque_max)


def _batch(rows):
    """Plan ``rows`` (3 PlanParams) in one batch, all with the same key: one
    compiled program for the file's batches."""
    batch = jax.tree_util.tree_map(lambda *xs: jnp.stack(xs), *rows)
    return planner.plan_batch(batch, jnp.stack([jax.random.key(5)] * 3), STATIC)


P, STATIC = plan_inputs(SCENARIO)


@pytest.mark.slow  # the checks-on planner's program: a minute and a half of a 2-core CI worker
def test_torque_and_base_reaction_peaks_match_pinocchio_and_trip_their_bits():
    p = P
    o = jax.tree_util.tree_map(lambda x: x[0], _batch([p] * 3))
    got = (float(o.peak_tau_frac), float(o.peak_base_force_frac), float(o.peak_base_torque_frac))
    ref = _reference_peaks(p, o)
    # The base moves by ~1e-5 m/s and ~1e-6 rad/s at the station (the
    # reference holds it still): agreement to 1e-3.
    np.testing.assert_allclose(got, ref, rtol=1e-3)
    # Not vacuous: the arm loads its joints and the base (of order 10 N m).
    assert got[0] > 0.05 and ref[2] * float(p.base_torque_max) > 1.0

    bit = {k: v[0] for k, v in planner.FAILURE_MODES.items()}
    # Limits 2% under the peaks (each scaled alone) trip their bit; 2% over, not.
    for scale, tripped in ((0.98, True), (1.02, False)):
        rows = [
            p._replace(arm=p.arm._replace(tau_max=p.arm.tau_max * got[0] * scale)),
            p._replace(
                base_force_max=p.base_force_max * got[1] * scale, base_torque_max=p.base_torque_max * 1e3
            ),
            p._replace(
                base_torque_max=p.base_torque_max * got[2] * scale, base_force_max=p.base_force_max * 1e3
            ),
        ]
        ob = _batch(rows)
        fl = np.asarray(ob.failures)
        assert bool(fl[0] & bit["JOINT_TORQUE"]) == tripped, (scale, fl[0])
        assert bool(fl[1] & bit["BASE_REACTION"]) == tripped, (scale, fl[1])
        assert bool(fl[2] & bit["BASE_REACTION"]) == tripped, (scale, fl[2])
        assert not (fl[1:] & bit["JOINT_TORQUE"]).any()
        if tripped:
            assert not np.asarray(ob.success).any()


@pytest.mark.slow  # a second program (the checks off): half a minute of compilation
def test_the_checks_change_nothing_else_and_are_nan_when_off():
    """With the checks off the three peaks are NaN and no dynamics bit is
    set; every other field is the same as with them on (the checks only
    read the plan)."""
    p = P._replace(arm=P.arm._replace(tau_max=P.arm.tau_max * 0.01))  # JOINT_TORQUE when on
    keys = jnp.stack([jax.random.key(5)] * 3)
    rows = jax.tree_util.tree_map(lambda *xs: jnp.stack(xs), *[p] * 3)
    on = jax.tree_util.tree_map(lambda x: x[0], planner.plan_batch(rows, keys, STATIC))
    off = jax.tree_util.tree_map(
        lambda x: x[0], planner.plan_batch(rows, keys, STATIC._replace(dynamics=False))
    )
    new = ("peak_tau_frac", "peak_base_force_frac", "peak_base_torque_frac")
    dyn = planner.FAILURE_MODES["JOINT_TORQUE"][0] | planner.FAILURE_MODES["BASE_REACTION"][0]
    for k in new:
        assert np.isnan(float(getattr(off, k))) and np.isfinite(float(getattr(on, k)))
    assert int(off.failures) & dyn == 0 and int(on.failures) & planner.FAILURE_MODES["JOINT_TORQUE"][0]
    assert int(on.failures) & ~dyn == int(off.failures)
    assert not bool(on.success)
    for k in on._fields:
        if k not in new and k not in ("failures", "success"):
            np.testing.assert_array_equal(np.asarray(getattr(on, k)), np.asarray(getattr(off, k)), err_msg=k)


def test_the_check_points_include_both_sides_of_every_switch():
    """``dynamics_times`` holds, for every joint of every segment, a point
    within 1e-9 Δt_int before and after each of its two switching instants."""
    from jaxplan.planner.checks import SWITCH_EPS, dynamics_times

    rng = np.random.default_rng(4)
    T = 5.0
    q0, q1 = rng.uniform(-1, 1, (2, 6, 7))
    v0, v1 = rng.uniform(-0.08, 0.08, (2, 6, 7))
    seg = profiles.segment(jnp.asarray(q0), jnp.asarray(v0), jnp.asarray(q1), jnp.asarray(v1), T, 0.1)
    ts = np.asarray(dynamics_times(seg, T, 8))
    for k in range(6):
        for sw in np.concatenate([np.asarray(seg.t1[k]), T - np.asarray(seg.t3[k])]):
            for side in (-1, 1):
                want = np.clip(sw + side * SWITCH_EPS * T, 0, T)
                assert np.min(np.abs(ts[k] - want)) < 1e-12


def _qmul(a, b):
    """Hamilton product, scalar-last (Pinocchio's coefficient order)."""
    av, aw, bv, bw = a[:3], a[3], b[:3], b[3]
    return np.concatenate([aw * bv + bw * av + np.cross(av, bv), [aw * bw - av @ bv]])


def _scipy_free_floating(model, o, y0):
    """The base of the free-floating system, no force and no torque on it,
    the joints' θ̈ prescribed (the planned profile's, constant on each
    phase): Pinocchio's M(q) (CRBA) and nonlinear effects give the base's
    acceleration a_b = −M_bb⁻¹ (M_bm θ̈ + c_b); scipy's DOP853 integrates
    y = [p, quaternion (base → world), v, ω (base axes)] phase by phase.
    Returns the state at the end of every phase."""
    data = model.createData()
    t_way, q_way, qd_way = (np.asarray(getattr(o, k)) for k in ("t_way", "q_way", "qd_way"))
    T = t_way[1] - t_way[0]
    seg = planner.trajectory_segments(jnp.asarray(q_way), jnp.asarray(qd_way), T, o.qd_cap)

    def f(t, y, sk, ends, tk, lo, hi, qdd):
        q, qd, _ = (
            np.asarray(x) for x in profiles.evaluate(sk, *ends, T, jnp.asarray(np.clip(t - tk, lo, hi)))
        )
        quat = y[3:7] / np.linalg.norm(y[3:7])
        qp, v = np.concatenate([y[:3], quat, q]), np.concatenate([y[7:13], qd])
        M = pin.crba(model, data, qp)
        M = np.triu(M) + np.triu(M, 1).T  # CRBA fills the upper triangle
        a_b = -np.linalg.solve(M[:6, :6], M[:6, 6:] @ qdd + pin.nonLinearEffects(model, data, qp, v)[:6])
        R = pin.Quaternion(quat[3], *quat[:3]).toRotationMatrix()
        return np.concatenate([R @ y[7:10], 0.5 * _qmul(quat, np.concatenate([y[10:13], [0.0]])), a_b])

    y, out = np.asarray(y0, float), []
    for k in range(len(t_way) - 1):
        sk = jax.tree_util.tree_map(lambda x, k=k: np.asarray(x[k]), seg)
        ends = (q_way[k], qd_way[k], q_way[k + 1], qd_way[k + 1])
        cuts = np.sort(np.clip(np.concatenate([[0.0], np.asarray(sk.t1), T - np.asarray(sk.t3), [T]]), 0, T))
        for lo, hi in zip(cuts[:-1], cuts[1:], strict=True):
            if hi - lo > 1e-12:
                qdd = np.asarray(profiles.evaluate(sk, *ends, T, jnp.asarray(0.5 * (lo + hi)))[2])
                args = (sk, ends, t_way[k], lo, hi, qdd)
                sol = solve_ivp(
                    f, (t_way[k] + lo, t_way[k] + hi), y, "DOP853", rtol=1e-12, atol=1e-14, args=args
                )
                y = sol.y[:, -1].copy()
                y[3:7] /= np.linalg.norm(y[3:7])
            out.append(y.copy())
    return np.array(out)


def floated_by_pinocchio(p, o):
    """The base along ``o``'s flown trajectory, free-floating, by Pinocchio
    and scipy (``_scipy_free_floating``), from the state guidance leaves it
    in at t_start (its position and velocity at the first waypoint, the LOS
    attitude and rate there); and that attitude R0 (base → LVLH). Also used
    by ``benchmarks/floating_check.py``."""
    from jaxplan import los

    r0, v0 = np.asarray(o.base_way[0]), np.asarray(o.base_vel_way[0])
    R0, w0 = (np.asarray(x) for x in los.los_attitude(jnp.asarray(r0), jnp.asarray(v0)))  # base -> LVLH
    arm = {
        k: np.asarray(getattr(p.arm, k))
        for k in ("d", "a", "alpha", "theta_offset", "T_mount", "link_mass", "link_com", "link_inertia")
    }
    model, _ = _pinocchio_model(arm, {"mass": float(p.base_mass), "inertia": np.asarray(p.base_inertia)})
    qp = pin.Quaternion(R0)
    y0 = np.concatenate([r0, [qp.x, qp.y, qp.z, qp.w], R0.T @ v0, R0.T @ w0])
    return _scipy_free_floating(model, o, y0), R0


def _plan_floating(p):
    """``p`` planned free-floating (row 0 of a batch of 3, the file's shapes)."""
    static = STATIC._replace(free_floating=True)
    rows = jax.tree_util.tree_map(lambda *xs: jnp.stack(xs), *[p] * 3)
    return jax.tree_util.tree_map(
        lambda x: x[0], planner.plan_batch(rows, jnp.stack([jax.random.key(5)] * 3), static)
    )


def _free_floating_against_pinocchio(p, o):
    rng = np.random.default_rng(23)
    quat0 = attitude.normalize(jnp.asarray(rng.normal(size=4)))
    r0 = jnp.asarray([0.1, -5.5, 0.2])
    twist0 = jnp.asarray(rng.uniform(-1e-3, 1e-3, 6))  # the base drifting a little at t_start
    args = (p.base_mass, p.base_inertia, o.t_way, o.q_way, o.qd_way, o.qd_cap, r0, quat0, twist0)
    ff = jax.jit(dynamics.free_floating)(p.arm, *args)
    arm = {
        k: np.asarray(getattr(p.arm, k))
        for k in ("d", "a", "alpha", "theta_offset", "T_mount", "link_mass", "link_com", "link_inertia")
    }
    model, _ = _pinocchio_model(arm, {"mass": float(p.base_mass), "inertia": np.asarray(p.base_inertia)})
    qp = pin.Quaternion(np.asarray(attitude.dcm(quat0)).T)  # base → world
    ref = _scipy_free_floating(model, o, np.concatenate([r0, [qp.x, qp.y, qp.z, qp.w], twist0]))
    r = np.asarray(ff.r).reshape(-1, 3)
    R = [np.asarray(attitude.dcm(q)).T for q in np.asarray(ff.quat).reshape(-1, 4)]
    R_ref = [pin.Quaternion(y[6], y[3], y[4], y[5]).toRotationMatrix() for y in ref]
    ang = max(np.linalg.norm(pin.log3(a.T @ b)) for a, b in zip(R_ref, R, strict=True))
    pos = np.abs(r - ref[:, :3]).max()
    assert pos < 1e-6 and ang < 1e-6, (pos, ang)
    # Not vacuous: the arm moves and turns the base (by tenths of a radian here).
    moved = np.linalg.norm(pin.log3(R_ref[0].T @ R_ref[-1]))
    assert moved > 0.05 and np.abs(ref[:, :3] - ref[0, :3]).max() > 0.01, moved
    return pos, ang, moved


@pytest.mark.slow  # ~110 s on 2 cores: kept out of the default run's 5 minutes, run by CI
def test_free_floating_base_matches_pinocchio_forward_dynamics_integrated_by_scipy():
    """Along a planned trajectory (N_int 4), from a base drifting at t_start:
    the base's position and attitude by momentum conservation
    (``dynamics.free_floating``) agree with Pinocchio's forward dynamics of
    the free-floating system, integrated by scipy, within 1e-6 m and 1e-6
    rad at the end of every phase."""
    o = jax.tree_util.tree_map(lambda x: x[0], _batch([P] * 3))
    _free_floating_against_pinocchio(P, o)


@pytest.mark.slow  # the default planner's program (half a minute of compilation)
def test_free_floating_base_matches_pinocchio_over_a_default_plan():
    """The same over a default plan (N_int 24, two minutes of arm motion)."""
    p, static = plan_inputs(default_scenario())
    o = jax.jit(planner.plan, static_argnums=2)(p, jax.random.key(5), static)
    _free_floating_against_pinocchio(p, o)


@pytest.mark.slow  # a campaign program of its own (half a minute of compilation)
def test_inertial_keys_disperse_like_any_key():
    """``arm.link_mass``, ``arm.link_inertia``, ``chaser.inertia`` and
    ``arm.tau_max`` drawn per scenario reach the planner's checks: each
    scenario's drawn values are stored, and its peak torque fraction is that
    of its own draw (the same plan re-checked with the drawn limit)."""
    from tiny_campaign import TINY

    from jaxplan.campaign import campaign_from_dict
    from jaxplan.program import run_scenarios

    s = default_scenario()
    m = np.asarray(s.arm.link_mass)
    inertia = np.asarray(s.arm.link_inertia)
    data = {
        **TINY,
        "sweep": {},
        "scenario": {"planner": {"n_samples": 8, "n_int": 4, "dynamics_checks": True}},
        "dispersions": {
            **TINY["dispersions"],
            "arm.link_mass": {"dist": "uniform", "low": (0.8 * m).tolist(), "high": (1.2 * m).tolist()},
            "arm.link_inertia": {
                "dist": "uniform",
                "low": (0.9 * inertia).tolist(),
                "high": (1.1 * inertia).tolist(),
            },
            "chaser.inertia": {"dist": "uniform", "low": 120.0, "high": 180.0},
            "arm.tau_max": {"dist": "uniform", "low": 50.0, "high": 150.0},
        },
    }
    out, params = run_scenarios(campaign_from_dict(data), 0, np.arange(4))
    assert params["arm.link_mass"].shape == (4, 7) and params["arm.link_inertia"].shape == (4, 7, 3, 3)
    assert np.all(params["arm.link_mass"] >= 0.8 * m - 1e-12) and np.all(
        params["arm.link_mass"] <= 1.2 * m + 1e-12
    )
    assert np.all((params["arm.tau_max"] >= 50) & (params["arm.tau_max"] <= 150))
    assert len(np.unique(params["arm.tau_max"][:, 0])) == 4
    assert np.all(np.isfinite(out["peak_tau_frac"])) and np.all(out["peak_tau_frac"] > 0)
    # |tau| / tau_max per row: the same plan with its drawn limit halved doubles its fraction.
    half = {
        **data,
        "dispersions": {**data["dispersions"], "arm.tau_max": {"dist": "uniform", "low": 25.0, "high": 75.0}},
    }
    out2, params2 = run_scenarios(campaign_from_dict(half), 0, np.arange(4))
    np.testing.assert_allclose(params2["arm.tau_max"], 0.5 * params["arm.tau_max"], rtol=1e-12)
    np.testing.assert_allclose(out2["peak_tau_frac"], 2 * out["peak_tau_frac"], rtol=1e-9)


@pytest.mark.slow  # the free-floating planner's program (a minute of compilation)
def test_free_floating_plans_are_judged_on_the_base_pinocchio_floats():
    """``chaser.mode: free-floating``: the Outcome's base positions at the
    waypoints, and eqs. (1)–(4) at t_f, are those of the base that
    Pinocchio's forward dynamics of the free-floating system (integrated
    by scipy from the state guidance holds at t_start) gives along the
    flown trajectory; the FoV margin and the drift are the floating base's."""
    from jaxplan import kinematics

    o = _plan_floating(P)
    ref, R0 = floated_by_pinocchio(P, o)
    # The last phase of every segment ends on its waypoint.
    n_seg = len(o.t_way) - 1
    ends = ref.reshape(n_seg, -1, ref.shape[-1])[:, -1]
    np.testing.assert_allclose(np.asarray(o.base_way[1:]), ends[:, :3], atol=1e-6)
    # Eqs. (1)-(4) at t_f on the reference base.
    y = ends[-1]
    R = pin.Quaternion(y[6], y[3], y[4], y[5]).toRotationMatrix()
    Tb = jnp.asarray(np.block([[R, y[:3, None]], [np.zeros((1, 3)), np.ones((1, 1))]]))
    ee = np.asarray(kinematics.forward(P.arm, Tb, o.q_way[-1]))
    assert abs(np.linalg.norm(ee[:3, 3] - np.asarray(o.grasp_way[-1])) - float(o.pos_error)) < 1e-6
    # The base turned (not vacuous), and the drift and FoV are the floating base's.
    turned = np.rad2deg(np.linalg.norm(pin.log3(R0.T @ R)))
    # (the drift is taken from the LOS attitude of each row, which turns by
    # tenths of a degree as the base floats off its station)
    assert turned > 1.0 and float(o.peak_base_drift_deg) >= turned - 1.0
    assert np.isnan(float(o.peak_base_force_frac)) and np.isfinite(float(o.peak_tau_frac))
    assert not int(o.failures) & planner.FAILURE_MODES["BASE_REACTION"][0]


@pytest.mark.slow  # the free-floating planner's program, shared with the test above
def test_free_floating_plan_on_a_heavy_base_captures_where_pinocchio_floats_it():
    """On a base heavy enough to float (5,000 kg, 7,500 kg·m², the
    ``envisat-free-floating-heavy`` campaign's): the free-floating plan's
    capture configuration, on the base that Pinocchio's forward dynamics
    (integrated by scipy along the flown trajectory) floats to by t_f,
    puts the end-effector on the grasp frame within the capture
    tolerances, and the Outcome says success. Not vacuous: on the base
    held at its LOS pose (free-flying) the same configuration misses by
    more than the tolerance, so the base's drift was planned for."""
    from jaxplan import kinematics, los

    p = P._replace(base_mass=jnp.asarray(5000.0), base_inertia=7500.0 * jnp.eye(3))
    o = _plan_floating(p)
    y = floated_by_pinocchio(p, o)[0][-1]
    R = pin.Quaternion(y[6], y[3], y[4], y[5]).toRotationMatrix()
    Tb = np.block([[R, y[:3, None]], [np.zeros((1, 3)), np.ones((1, 1))]])
    grasp = np.asarray(o.grasp_way[-1])

    def miss(T_base):
        ee = np.asarray(kinematics.forward(p.arm, jnp.asarray(T_base), o.q_way[-1]))
        return float(np.linalg.norm(ee[:3, 3] - grasp))

    assert miss(Tb) < float(p.tol_position), miss(Tb)
    assert bool(o.success), int(o.failures)
    # The same configuration on the base at the same place but held at the
    # LOS attitude there (free-flying): a miss, so the drift was planned for.
    r_f = jnp.asarray(y[:3])
    R_los = np.asarray(los.los_attitude(r_f, jnp.asarray(R @ y[7:10]))[0])
    held = np.block([[R_los, y[:3, None]], [np.zeros((1, 3)), np.ones((1, 1))]])
    turned = np.rad2deg(np.linalg.norm(pin.log3(R_los.T @ R)))
    assert turned > 0.5, turned
    assert miss(held) > float(p.tol_position), (miss(held), turned)


@pytest.mark.slow  # the timeline's program (guidance and tumble) besides the file's planner
def test_floating_the_last_segment_again_is_floating_the_whole_changed_plan():
    """``drifted_tail`` (the closing passes of the free-floating plan) floats
    only the last segment again, from the base state at the last waypoint:
    for a plan whose capture state changed, it gives the rows of ``drifted``
    along the whole changed plan, to the integrator's rounding, and leaves
    the rows before the last waypoint as they were."""
    from jaxplan.planner import floating, horizon

    static = STATIC._replace(free_floating=True)
    o = jax.tree_util.tree_map(lambda x: x[0], _batch([P] * 3))
    p = P._replace(arm=P.arm._replace(q_min=planner.branch_limits(P)[0], q_max=planner.branch_limits(P)[1]))
    tl = jax.jit(horizon.timeline, static_argnums=1)(p, static)
    idx = jnp.round(o.t_way / p.guidance.dt).astype(jnp.int32)
    whole = jax.jit(floating.drifted, static_argnums=1)
    tail = jax.jit(floating.drifted_tail, static_argnums=1)
    q2 = o.q_way.at[-1].add(jnp.asarray([0.02, -0.01, 0.015, 0.0, -0.02, 0.01, 0.0]))
    qd2 = o.qd_way.at[-1].multiply(0.9)
    before = whole(p, static, tl, idx, o.q_way, o.qd_way, o.qd_cap)
    after = whole(p, static, tl, idx, q2, qd2, o.qd_cap)
    got = tail(p, static, before, idx, q2, qd2, o.qd_cap)
    m = static.max_steps_int
    j0 = (o.q_way.shape[0] - 2) * m
    np.testing.assert_array_equal(np.asarray(got.ff_T[: j0 + 1]), np.asarray(before.ff_T[: j0 + 1]))
    np.testing.assert_allclose(np.asarray(got.ff_T), np.asarray(after.ff_T), rtol=0, atol=1e-9)
    np.testing.assert_allclose(np.asarray(got.ff_xb), np.asarray(after.ff_xb), rtol=0, atol=1e-9)
    # Not vacuous: the change moved the last segment's base.
    assert np.abs(np.asarray(after.ff_T[j0 + 1 :]) - np.asarray(before.ff_T[j0 + 1 :])).max() > 1e-5


def _floating_capture(p):
    """``p`` on its branch's limits, the free-floating static, the timeline,
    the free-flying capture state and the waypoints' rows (as ``plan``)."""
    from jaxplan.planner import horizon

    static = STATIC._replace(free_floating=True)
    b_min, b_max = planner.branch_limits(p)
    p = p._replace(arm=p.arm._replace(q_min=b_min, q_max=b_max))
    tl = horizon.timeline(p, static)
    cap = planner.capture_state(p, static, tl)
    idx = cap.i_f - static.n_int * tl.m + tl.m * jnp.arange(static.n_int + 1, dtype=jnp.int32)
    return p, static, tl, cap, idx


def _closed(p, key):
    """The free-flying plan of ``p`` closed on its own floated base
    (``planner.closed``, the first candidate of ``floating_plan``): its rank
    (miss), the floated base's rows and where they start, and t_f's row."""

    p, static, tl, cap, idx = _floating_capture(p)
    cap, hist = planner.approach(p, static, tl, cap, idx, key)
    cap, _, miss, ff_T, _ = planner.closed(p, static, tl, idx, cap, hist)
    return miss, ff_T, idx[0], cap.i_f


@pytest.mark.slow  # the approach and the closing passes: a program of their own
def test_a_closed_plan_that_loses_the_target_from_view_ranks_after_any_that_keeps_it():
    """``floating_plan`` flies the closed plan that misses least among those
    whose floated base keeps the target inside the FoV up to t_f: a plan
    that loses it is ranked by ``FOV_RANK`` plus its miss. Here the FoV is
    recomputed in NumPy from the floated base's rows (the angle between the
    boresight x̂ and the line of sight to the target's centre, plus the
    half-angle its bounding sphere subtends, against half the FoV): on the
    default 400 kg base the arm turns the base out of view, on a 5 t base
    it does not, and the rank says so in both."""
    run = jax.jit(_closed)
    heavy = P._replace(base_mass=jnp.asarray(5000.0), base_inertia=7500.0 * jnp.eye(3))
    seen = []
    for p in (P, heavy):
        miss, ff_T, i0, i_f = (np.asarray(x) for x in run(p, jax.random.key(5)))
        T = ff_T[: int(i_f) - int(i0) + 1]
        r = T[:, :3, 3]
        d = np.linalg.norm(r, axis=1)
        cosang = np.einsum("ni,ni->n", T[:, :3, 0], -r / d[:, None])
        half = np.arcsin(float(p.target_radius) / d)  # the target's bounding sphere
        margin = 0.5 * float(p.fov) - np.arccos(np.clip(cosang, -1, 1)) - half
        lost = bool(np.any(margin < 0))
        assert (float(miss) >= planner.FOV_RANK) == lost, (float(miss), margin.min())
        seen.append((lost, np.rad2deg(margin.min())))
    assert seen[0][0] and not seen[1][0], seen  # not vacuous: one of each


def _newton_closing(p, steps):
    """A plan on a free-floating base: the free-flying capture state,
    waypoints on the straight line to it at rest, the base floated along
    them; then the capture configuration by ``steps`` Newton steps of
    ``planner.floated_newton``. Returns both configurations' waypoints,
    the rows, the base state at t_start and the grasp frame."""
    from jaxplan.planner import floating, horizon
    from jaxplan.planner.params import profile_cap

    p, static, tl, cap, idx = _floating_capture(p)
    s = (jnp.arange(1, static.n_int, dtype=p.q0.dtype) / static.n_int)[:, None]
    hist = (p.q0[None] + s * (cap.q - p.q0)[None], jnp.zeros((static.n_int - 1, p.q0.shape[0]), p.q0.dtype))
    qd_cap = profile_cap(p)
    tl_ff = floating.drifted(p, static, tl, idx, *planner.waypoints(p, cap, hist), qd_cap)
    q_n = planner.floated_newton(p, static, tl_ff, idx, cap, hist, qd_cap, steps)
    ways = [planner.waypoints(p, cap._replace(q=q), hist) for q in (cap.q, q_n)]
    Tb0, xb0 = horizon.base_at(tl, idx[0])
    return ways, idx, qd_cap, Tb0[:3, 3], xb0[:3], horizon.grasp_at(p, tl, cap.i_f).T


@pytest.mark.slow  # the timeline, the capture state and the Newton closing: a program of their own
def test_the_newton_closing_puts_the_grasp_on_the_base_pinocchio_floats_to():
    """``planner.floated_newton`` (the closing's Newton steps): the
    configuration that six steps return on a 5 t base, flown along the last
    segment on the base that Pinocchio's forward dynamics of the
    free-floating system (integrated by scipy from t_start along the whole
    changed plan) floats to by t_f, puts the end-effector on the grasp
    frame within a tenth of the capture tolerances. Not vacuous: the
    configuration it started from (solved for the base held at its LOS
    pose) misses by more than the tolerance on the base that configuration
    floats to."""
    from types import SimpleNamespace

    from jaxplan import kinematics
    from jaxplan.planner.ik import orientation_error

    # The 5 t base of envisat-free-floating-heavy: on the light default base
    # this straight-line plan turns the base so far (a 2.9 m miss) that the
    # grasp frame leaves the arm's reach from the base it floats to.
    p = P._replace(base_mass=jnp.asarray(5000.0), base_inertia=7500.0 * jnp.eye(3))
    ways, idx, qd_cap, r0, v0, T_gr = jax.jit(_newton_closing, static_argnums=1)(p, 6)
    errs = []
    for q_way, qd_way in ways:
        o = SimpleNamespace(
            t_way=np.asarray(idx) * float(P.guidance.dt),
            q_way=q_way,
            qd_way=qd_way,
            qd_cap=qd_cap,
            base_way=np.asarray(r0)[None],
            base_vel_way=np.asarray(v0)[None],
        )
        y = floated_by_pinocchio(p, o)[0][-1]
        R = pin.Quaternion(y[6], y[3], y[4], y[5]).toRotationMatrix()
        Tb = jnp.asarray(np.block([[R, y[:3, None]], [np.zeros((1, 3)), np.ones((1, 1))]]))
        ee = kinematics.forward(p.arm, Tb, q_way[-1])
        errs.append(
            (
                float(jnp.linalg.norm(ee[:3, 3] - T_gr[:3, 3])),
                float(orientation_error(ee[:3, :3], T_gr[:3, :3])),
            )
        )
    (pos0, att0), (pos, att) = errs
    assert pos < 0.1 * float(P.tol_position) and att < 0.1 * float(P.tol_attitude), errs
    assert pos0 > float(P.tol_position), errs
