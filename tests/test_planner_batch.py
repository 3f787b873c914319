"""The default NOISBPP planner, batched: every capture it calls successful
re-checked from scratch (eqs. 1-4), its joint trajectories against eqs.
(6)-(8) by finite differences, vmap equal to the single plan, one
scenario's failure leaving its neighbours untouched, and every failure mode
provoked and detected. All plan batches of 12 of the default scenario: one
compiled batch program (and one single-plan program) for the whole file,
which the test run gives to one worker."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from compile_count import count_compiles
from scipy.integrate import solve_ivp
from scipy.spatial.transform import Rotation

from jaxplan import kinematics, planner
from jaxplan.scenario import default_scenario, make_arm, plan_inputs

N = 12  # every batch of this file: one compiled program
FULL_PARAMS, FULL_STATIC = plan_inputs(default_scenario())
PARAMS, STATIC = FULL_PARAMS, FULL_STATIC
plan = jax.jit(planner.plan, static_argnums=2)


def _target_at(t, scn):
    """Target attitude and rate at t by scipy's adaptive integrator (independent of RK4)."""
    J = np.asarray(scn.target.inertia)

    def rhs(_, y):
        q, w = y[:4], y[4:]
        q1, q2, q3, q4 = q
        Xi = np.array([[q4, -q3, q2], [q3, q4, -q1], [-q2, q1, q4], [-q1, -q2, -q3]])
        return np.concatenate([0.5 * Xi @ w, np.linalg.solve(J, np.cross(J @ w, w))])

    y0 = np.concatenate([scn.target.q0, scn.target.omega0])
    sol = solve_ivp(rhs, (0, t), y0, rtol=1e-12, atol=1e-12, method="DOP853")
    q = sol.y[:4, -1]
    return q / np.linalg.norm(q), sol.y[4:, -1]


def _los_pose(r):
    """LOS base pose written from its definition (valid away from the orbit normal)."""
    x = -r / np.linalg.norm(r)
    z = np.array([0, 0, 1.0]) - x[2] * x
    z /= np.linalg.norm(z)
    T = np.eye(4)
    T[:3, :3] = np.column_stack([x, np.cross(z, x), z])
    T[:3, 3] = r
    return T


@pytest.mark.slow  # 12 plans re-checked by scipy (the failure-mode test compiles the batch program anyway)
def test_successful_captures_satisfy_eqs_1_to_4():
    """Every capture the checks call successful is re-checked from scratch:
    the grasp frame by scipy integration of eqs. (13)-(15), the base by the LOS
    definition, the end-effector twist by finite differences of FK along the
    returned joint and base motion."""
    scn = default_scenario()
    n = N
    batch = jax.tree_util.tree_map(lambda x: jnp.stack([x] * n), FULL_PARAMS)
    out = planner.plan_batch(batch, jax.random.split(jax.random.key(7), n), FULL_STATIC)
    arm = make_arm(scn)
    c = scn.capture
    checked = 0
    for i in range(n):
        if not bool(out.success[i]):
            continue
        o = jax.tree_util.tree_map(lambda x, i=i: np.asarray(x[i]), out)
        q_t, w_t = _target_at(float(o.t_capture), scn)
        Rt = Rotation.from_quat(q_t).as_matrix()  # body -> LVLH = A(q)^T
        r_gr = Rt @ np.asarray(scn.target.grasp_position)
        R_gr = Rt @ np.asarray(scn.target.grasp_rotation)
        w_gr = Rt @ w_t
        v_gr = np.cross(w_gr, r_gr)
        r_b, v_b = o.base_way[-1], o.base_vel_way[-1]
        q_f, qd_f = o.q_way[-1], o.qd_way[-1]

        def ee(s, r_b=r_b, v_b=v_b, q_f=q_f, qd_f=qd_f):
            Tb = _los_pose(r_b + s * v_b)
            return np.asarray(kinematics.forward(arm, jnp.asarray(Tb), jnp.asarray(q_f + s * qd_f)))

        T_ee = ee(0.0)
        assert np.linalg.norm(T_ee[:3, 3] - r_gr) < c.tol_position  # eq. (1)
        ang = np.linalg.norm(Rotation.from_matrix(T_ee[:3, :3].T @ R_gr).as_rotvec())
        assert np.rad2deg(ang) < c.tol_attitude_deg  # eq. (2)
        h = 1e-4
        Tp, Tm = ee(h), ee(-h)
        v_fd = (Tp[:3, 3] - Tm[:3, 3]) / (2 * h)
        W = (Tp[:3, :3] - Tm[:3, :3]) / (2 * h) @ T_ee[:3, :3].T
        w_fd = 0.5 * np.array([W[2, 1] - W[1, 2], W[0, 2] - W[2, 0], W[1, 0] - W[0, 1]])
        assert np.linalg.norm(v_fd - v_gr) < c.tol_velocity  # eq. (3)
        assert np.rad2deg(np.linalg.norm(w_fd - w_gr)) < c.tol_rate_deg_s  # eq. (4)
        # The whole returned trajectory stays inside the joint limits.
        assert np.all(o.q_way >= np.asarray(scn.arm.q_min)) and np.all(o.q_way <= np.asarray(scn.arm.q_max))
        checked += 1
    assert checked >= 1, "no successful capture to check"


@pytest.mark.slow  # 12 dispersed plans and their finite differences (the same batch program)
def test_joint_state_of_every_success_obeys_eqs_6_to_8_by_finite_differences():
    """Twelve dispersed scenarios (random tumble axis and rate, 0.5-2.7 deg/s,
    random target attitude): each success's ``joint_state`` is sampled at 64
    points per segment and its rates and accelerations taken by finite
    differences of θ alone; none may exceed the limits or leave the joint
    range. The trajectory also meets its own waypoints and the capture
    state."""
    n = N
    rng = np.random.default_rng(11)
    axis = rng.normal(size=(n, 3))
    axis /= np.linalg.norm(axis, axis=1, keepdims=True)
    omega = axis * rng.uniform(0.0087, 0.0471, size=(n, 1))
    quat = Rotation.random(n, random_state=12).as_quat()  # scalar-last
    batch = jax.tree_util.tree_map(lambda x: jnp.stack([x] * n), FULL_PARAMS)
    batch = batch._replace(omega0=jnp.asarray(omega), tq0=jnp.asarray(quat))
    out = planner.plan_batch(batch, jax.random.split(jax.random.key(5), n), FULL_STATIC)
    arm = make_arm(default_scenario())
    qd_max, qdd_max = np.asarray(arm.qd_max), np.asarray(arm.qdd_max)
    checked = 0
    for i in range(n):
        o = jax.tree_util.tree_map(lambda x, i=i: x[i], out)
        t_way = np.asarray(o.t_way)
        q_w, qd_w, _ = (np.asarray(x) for x in planner.joint_state(o, t_way))
        np.testing.assert_allclose(q_w, np.asarray(o.q_way), atol=1e-9)
        np.testing.assert_allclose(qd_w, np.asarray(o.qd_way), atol=1e-9)
        if not bool(o.success):
            continue
        h = (t_way[1] - t_way[0]) / 64
        tt = t_way[0] + h * np.arange((len(t_way) - 1) * 64 + 1)
        q = np.asarray(planner.joint_state(o, tt)[0])
        assert np.all(q >= np.asarray(arm.q_min)) and np.all(q <= np.asarray(arm.q_max))  # eq. (6)
        assert np.max(np.abs(np.diff(q, axis=0)) / h / qd_max) <= 1 + 1e-6  # eq. (7)
        assert np.max(np.abs(np.diff(q, 2, axis=0)) / h**2 / qdd_max) <= 1 + 1e-6  # eq. (8)
        # The planner's own claims agree with the finite differences.
        assert float(o.peak_qd_frac) <= 1.0 and float(o.peak_qdd_frac) <= 1.0
        # The elbow keeps its branch (arm.branch_margin): it never crosses
        # its singularity at 0, on the side where it starts.
        q4_0 = float(FULL_PARAMS.q0[3])
        assert np.all(np.sign(q[:, 3]) == np.sign(q4_0)), "the elbow crossed 0"
        checked += 1
    assert checked >= n // 2, f"only {checked} of {n} captures to check"


def _batch(n):
    return jax.tree_util.tree_map(lambda x: jnp.stack([x] * n), PARAMS)


@pytest.mark.slow  # compiles the single-scenario program beside the batch one (40-50 s)
def test_vmap_equals_single_and_failures_stay_isolated():
    n = N
    base = _batch(n)
    rng = np.random.default_rng(0)
    base = base._replace(omega0=jnp.asarray(rng.normal(size=(n, 3)) * 0.03))
    keys = jax.random.split(jax.random.key(1), n)
    with count_compiles() as first:
        ob = planner.plan_batch(base, keys, STATIC)
        jax.block_until_ready(ob)
    for i in range(3):
        oi = plan(jax.tree_util.tree_map(lambda x, i=i: x[i], base), keys[i], STATIC)
        assert int(oi.failures) == int(ob.failures[i])
        for a, b in zip(ob, oi, strict=True):
            np.testing.assert_allclose(np.asarray(a)[i], np.asarray(b), rtol=1e-9, atol=1e-9)
    # Poison scenario 1 with a NaN, and scenario 2 with an unreachable grasp point.
    poisoned = base._replace(
        omega0=base.omega0.at[1, 0].set(jnp.nan),
        grasp_p=base.grasp_p.at[2].set(jnp.asarray([30.0, 0.0, 0.0])),
    )
    with count_compiles() as second:
        op = planner.plan_batch(poisoned, keys, STATIC)
        jax.block_until_ready(op)
    # Different parameter values (NaN and an unreachable grasp included): one program.
    assert first.count("plan") <= 1 and second.count("plan") == 0
    bit = {k: v[0] for k, v in planner.FAILURE_MODES.items()}
    assert int(op.failures[1]) & bit["NONFINITE"]
    assert not bool(op.success[1])
    assert int(op.failures[2]) & bit["IK_FAILED"]
    assert int(op.failures[2]) & bit["CAPTURE_MISS"]
    for a, b in zip(op, ob, strict=True):  # the neighbours of the poisoned rows are untouched
        np.testing.assert_array_equal(np.asarray(a)[0], np.asarray(b)[0])
        np.testing.assert_array_equal(np.asarray(a)[3:], np.asarray(b)[3:])


@pytest.mark.slow  # ~110 s on 2 cores: kept out of the default run's 5 minutes, run by CI
def test_each_failure_mode_is_provoked_and_detected():
    """One purpose-built scenario per failure mode, planned in one batch
    (the file's one compiled program): each gets its own bit."""
    p = PARAMS
    g = p.guidance
    deg = np.pi / 180
    cases = {
        # 1e-5 m/s² of thrust cannot bring the base 51 m in t_max.
        "BASE_TIMEOUT": p._replace(guidance=g._replace(u_max=jnp.asarray(1e-5))),
        # No APF, a start on the far side of a fixed station: straight through the target.
        "KEEP_OUT": p._replace(
            guidance=g._replace(k_p=jnp.asarray(0.0), r0=jnp.asarray([0.0, 50.0, 0.0])),
            face_grasp=jnp.asarray(False),
        ),
        # A body sphere of 3 m around a grasp point at 1.8 m: the hand must enter it.
        "ARM_COLLISION": p._replace(body_radius=jnp.asarray(3.0)),
        "IK_FAILED": p._replace(grasp_p=jnp.asarray([30.0, 0.0, 0.0])),
        "CAPTURE_MISS": p._replace(grasp_p=jnp.asarray([30.0, 0.0, 0.0])),
        # The arm starts 0.05 rad beyond joint 1's upper limit.
        "JOINT_LIMIT": p._replace(q0=p.q0.at[0].set(p.arm.q_max[0] + 0.05)),
        "NONFINITE": p._replace(omega0=p.omega0.at[0].set(jnp.nan)),
        "JOINT_RATE": p._replace(arm=p.arm._replace(qd_max=jnp.full(7, 1e-3))),
        "JOINT_ACCEL": p._replace(arm=p.arm._replace(qdd_max=jnp.full(7, 1e-4))),
        "NEAR_SINGULAR": p._replace(w_min=jnp.asarray(1e3)),
        # A 10° sensor cone cannot hold a 2 m sphere at 5.5 m (it subtends 42.6°).
        "FOV_LOST": p._replace(fov=jnp.asarray(10 * deg)),
    }
    # The dynamics modes need the checks compiled in (planner.dynamics_checks):
    # tests/test_dynamics_checks.py provokes them.
    assert set(cases) == set(planner.FAILURE_MODES) - {"JOINT_TORQUE", "BASE_REACTION"}
    names = list(cases)
    rows = [cases[n] for n in names] + [p] * (N - len(names))  # padded with the nominal scenario
    batch = jax.tree_util.tree_map(lambda *xs: jnp.stack(xs), *rows)
    keys = jax.random.split(jax.random.key(3), N)
    with count_compiles() as cc:
        o = planner.plan_batch(batch, keys, STATIC)
        jax.block_until_ready(o)
    assert cc.count("plan") <= 1
    fl = np.asarray(o.failures)
    for i, name in enumerate(names):
        bit, serious = planner.FAILURE_MODES[name]
        assert fl[i] & bit, f"{name} not detected (bits {fl[i]:#x})"
        if serious:
            assert not bool(o.success[i]), name
    # The detections come from the metrics they are defined on.
    i = names.index
    assert float(o.min_keep_out_h[i("KEEP_OUT")]) < 0
    assert float(o.min_clearance[i("ARM_COLLISION")]) < 0
    assert float(o.peak_qd_frac[i("JOINT_RATE")]) > 1
    assert float(o.peak_qdd_frac[i("JOINT_ACCEL")]) > 1
    assert float(o.fov_margin_deg[i("FOV_LOST")]) < 0
    assert not np.isfinite(float(o.t_arrival[i("BASE_TIMEOUT")]))
