"""NOISBPP planner, its parts: station choice, IK, branch limits, clearances.
(The full planner, batched: tests/test_planner_batch.py.)"""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from jaxplan import kinematics, planner
from jaxplan._util import cast_floats
from jaxplan.planner.clearance import clearances_of_q_soa
from jaxplan.planner.ik import dls, limit_weights
from jaxplan.scenario import default_scenario, make_arm, plan_inputs

# A small planner (fast to compile) on the default scenario.
SCN = default_scenario().replace(planner={"n_samples": 64, "n_int": 12, "dt_int": 5.0})
PARAMS, STATIC = plan_inputs(SCN)


def test_select_station_faces_the_grasp_path():
    """The station lies on the stand-off sphere, along a direction the grasp
    point visits; a grasp that dwells near one direction gets that one."""
    station = jnp.asarray([0.0, -5.5, 0.0])
    # Grasp spinning on a cone of half-angle 30 deg about z: any cone point
    # is visited equally; the pick must be one of them (30 deg from z).
    t = jnp.linspace(0.0, 4 * np.pi, 800)
    h = np.deg2rad(30.0)
    path = 1.8 * jnp.stack([np.sin(h) * jnp.cos(t), np.sin(h) * jnp.sin(t), np.cos(h) * jnp.ones_like(t)], 1)
    d = np.asarray(planner.select_station(path, station))
    np.testing.assert_allclose(np.linalg.norm(d), 5.5, rtol=1e-12)
    np.testing.assert_allclose(np.degrees(np.arccos(d[2] / 5.5)), 30.0, atol=1e-9)
    # A grasp that sweeps a quarter circle once, then rests at -x: the station is at -x.
    sweep = jnp.linspace(0.0, 0.5 * np.pi, 100)
    half = jnp.stack([jnp.cos(sweep), jnp.sin(sweep), jnp.zeros_like(sweep)], 1)
    rest = jnp.tile(jnp.asarray([[-1.0, 0.0, 0.0]]), (300, 1))
    d = np.asarray(planner.select_station(1.8 * jnp.concatenate([half, rest]), station))
    np.testing.assert_allclose(d, [-5.5, 0.0, 0.0], atol=1e-9)
    # Counted over rows 400..599 only (the capture window), where the grasp
    # rests at +y after 400 rows at -x: the station is at +y, though -x
    # dominates the horizon.
    path = 1.8 * jnp.concatenate(
        [
            jnp.tile(jnp.asarray([[-1.0, 0.0, 0.0]]), (400, 1)),
            jnp.tile(jnp.asarray([[0.0, 1.0, 0.0]]), (200, 1)),
        ]
    )
    np.testing.assert_allclose(np.asarray(planner.select_station(path, station)), [-5.5, 0.0, 0.0], atol=1e-9)
    d = np.asarray(planner.select_station(path, station, jnp.asarray(400), jnp.asarray(599)))
    np.testing.assert_allclose(d, [0.0, 5.5, 0.0], atol=1e-9)


def test_limit_weighted_dls_moves_a_joint_near_its_limit_less():
    """Weighted least norm: the same task, the joint near its limit moves
    less than with plain DLS, and the task-space step is still achieved."""
    rng = np.random.default_rng(3)
    J = jnp.asarray(rng.normal(size=(6, 7)))
    e = jnp.asarray(rng.normal(size=6)) * 1e-2
    q = jnp.zeros(7).at[2].set(4.6)
    lo, hi = -4.712 * jnp.ones(7), 4.712 * jnp.ones(7)
    w = limit_weights(q, lo, hi)
    assert float(w[0]) == 1.0 and float(w[2]) > 10.0
    dq_plain = dls(J, e, 0.0)
    dq_w = dls(J, e, 0.0, w)
    assert abs(float(dq_w[2])) < abs(float(dq_plain[2]))
    np.testing.assert_allclose(J @ dq_w, e, atol=1e-12)
    np.testing.assert_allclose(J @ dq_plain, e, atol=1e-12)


def test_branch_limits_keep_each_marked_joint_on_its_side_of_zero():
    """By hand: a joint with margin m > 0 keeps the sign of its start with
    |q| >= m; a free joint (m = 0) or one starting within m of 0 keeps the
    arm's own limits."""
    p = PARAMS._replace(
        q0=jnp.asarray([-1.0, 0.05, 1.0, -1.8, 0.3, 0.0, 2.0]),
        branch_margin=jnp.asarray([0.2, 0.1, 0.0, 0.15, 0.5, 0.1, 0.3]),
    )
    lo, hi = (np.asarray(x) for x in planner.branch_limits(p))
    L = 4.712
    np.testing.assert_allclose(lo, [-L, -L, -L, -L, -L, -L, 0.3])
    np.testing.assert_allclose(hi, [-0.2, L, L, -0.15, L, L, L])


# Compiled once for the IK tests below (eagerly, every call traced its loop anew).
_ik = jax.jit(planner.ik_dls, static_argnums=5)


def test_ik_reaches_a_pose_made_by_forward_kinematics():
    arm = make_arm(default_scenario())
    rng = np.random.default_rng(3)
    Tb = np.eye(4)
    Tb[:3, :3] = Rotation.random(random_state=rng).as_matrix()
    Tb[:3, 3] = [1.0, -5.0, 0.3]
    for _ in range(5):
        q_star = rng.uniform(-2, 2, 7)
        T_d = kinematics.forward(arm, jnp.asarray(Tb), jnp.asarray(q_star))
        q_init = q_star + rng.uniform(-0.3, 0.3, 7)
        q, ok, it, res = _ik(arm, jnp.asarray(Tb), T_d, jnp.asarray(q_init), 0.05, 60, 1e-6, 1e-6)
        assert bool(ok) and int(it) < 60 and float(res) < 2e-6
        T = np.asarray(kinematics.forward(arm, jnp.asarray(Tb), q))
        np.testing.assert_allclose(T, np.asarray(T_d), atol=1e-5)


def test_ik_flags_an_unreachable_pose():
    arm = make_arm(default_scenario())
    T_d = jnp.eye(4).at[:3, 3].set(jnp.asarray([20.0, 0.0, 0.0]))
    _, ok, it, res = _ik(arm, jnp.eye(4), T_d, jnp.zeros(7), 0.05, 60, 1e-4, 1e-3)
    assert not bool(ok) and int(it) == 60 and float(res) > 10


@pytest.mark.parametrize("dtype", ["float64", "float32"])
def test_clearances_against_numpy_geometry(dtype):
    """Link-capsule clearances of 40 random configurations on a rotated,
    offset base against a NumPy computation from `link_frames`: the target
    sphere against each link axis (closest point by projection, checked by
    dense sampling), the base cube at 5 points of each link beyond the second.
    In float32 too (``planner.cloud_precision``), to its precision: the
    arm has links of no length, whose guard must not vanish in float32."""
    p = PARAMS
    Tb = np.eye(4)
    Tb[:3, :3] = Rotation.from_rotvec([0.2, 0.4, -0.3]).as_matrix()
    Tb[:3, 3] = [0.3, -1.2, 0.4]
    rng = np.random.default_rng(5)
    lo, hi = np.asarray(p.arm.q_min), np.asarray(p.arm.q_max)
    q = lo + (hi - lo) * rng.random((40, len(lo)))
    args = (p, jnp.asarray(Tb), jnp.asarray(q.T))
    args = cast_floats(args, dtype)
    c_t, c_b = clearances_of_q_soa(*args)
    assert c_t.dtype == dtype
    tol = 1e-12 if dtype == "float64" else 2e-5
    body, link, half = float(p.body_radius), float(p.link_radius), float(p.base_half)
    for k in range(len(q)):
        frames, T_ee = kinematics.link_frames(p.arm, jnp.asarray(Tb), jnp.asarray(q[k]))
        pts = np.vstack([np.asarray(frames)[:, :3, 3], np.asarray(T_ee)[:3, 3]])
        a, b = pts[:-1], pts[1:]
        den = np.maximum(np.einsum("ij,ij->i", b - a, b - a), 1e-300)  # some links have no length
        t = np.clip(np.einsum("ij,ij->i", -a, b - a) / den, 0, 1)
        d_exact = np.linalg.norm(a + t[:, None] * (b - a), axis=1).min()
        dense = a[:, None] + np.linspace(0, 1, 4001)[None, :, None] * (b - a)[:, None]
        assert np.linalg.norm(dense, axis=2).min() - d_exact < 1e-4
        assert float(c_t[k]) == pytest.approx(d_exact - body - link, abs=tol)
        box = []
        for j in range(2, len(a)):
            for s in np.linspace(0, 1, 5):
                x = Tb[:3, :3].T @ (a[j] + s * (b[j] - a[j]) - Tb[:3, 3])  # base axes
                e = np.abs(x) - half
                box.append(np.linalg.norm(np.maximum(e, 0)) + min(e.max(), 0))
        assert float(c_b[k]) == pytest.approx(min(box) - link, abs=tol)


@pytest.mark.parametrize("guided", [False, True])
def test_the_float32_configuration_cloud_scores_and_chooses_as_float64_does(guided):
    """``planner.cloud_precision: float32`` (issue 24): on 16 clouds of 256
    configurations around the default arm's start (the base 6 m from the
    target, aims at the FK of other configurations), the float32 costs have
    the float64 ones' finite set, agree to 1e-5 relative, and the sample
    that the float32 arg-min picks costs, in float64, the float64 minimum
    to twice that: what the choice needs."""
    p = PARAMS
    rng = np.random.default_rng(11)
    Tb = jnp.eye(4).at[:3, 3].set(jnp.array([0.0, -6.0, 0.0]))
    f32 = jnp.float32

    def cost(dtype, q, q_prev, T_aim):
        args = (p, jnp.asarray(5.0), q, q_prev, 0.0 * q_prev, Tb, T_aim, jnp.asarray(0.7))
        args = cast_floats(args, dtype)
        return planner.config_cost(args[0], args[1], guided, *args[2:]).astype(jnp.float64)

    both = jax.jit(lambda *a: (cost(jnp.float64, *a), cost(f32, *a)))
    n_finite, n_clouds = 0, 16
    for _ in range(n_clouds):
        q_prev = np.asarray(p.q0) + rng.uniform(-0.3, 0.3, 7)
        q = jnp.asarray(q_prev[:, None] + rng.uniform(-0.4, 0.4, (7, 256)))
        T_aim = kinematics.forward(p.arm, Tb, jnp.asarray(q_prev + rng.uniform(-0.5, 0.5, 7)))
        c64, c32 = (np.asarray(c) for c in both(q, jnp.asarray(q_prev), T_aim))
        fin = np.isfinite(c64)
        np.testing.assert_array_equal(np.isfinite(c32), fin)
        n_finite += int(fin.sum())
        np.testing.assert_allclose(c32[fin], c64[fin], rtol=1e-5)
        if fin.any():
            best64 = np.min(c64[fin])
            assert c64[np.argmin(np.where(fin, c32, np.inf))] <= best64 * (1 + 2e-5)
    assert n_finite > n_clouds * 128  # not vacuous: most samples are clear of both bodies


def test_cloud_precision_reaches_the_planner_and_a_float32_step_chooses_as_float64():
    """The key sets the static flag, and ``choose_configuration`` with it
    (the code the planner runs) returns float64 costs that agree with the
    float64 step's to 1e-5 and the same waypoint, on 8 steps of a real
    box around the default arm's start (the base 6 m from the target)."""
    from jaxplan.planner import noisbpp, sampling
    from jaxplan.planner.capture import CaptureState
    from jaxplan.scenario import plan_static

    assert not plan_static(SCN).cloud_f32
    assert plan_static(SCN.replace(planner={"cloud_precision": "float32"})).cloud_f32
    p = PARAMS
    arm, n_s, N = p.arm, STATIC.n_samples, len(p.q0)
    n_g = n_s // 2
    Tb = jnp.eye(4).at[:3, 3].set(jnp.array([0.0, -6.0, 0.0]))
    T = jnp.asarray(5.0)
    rng = np.random.default_rng(13)

    def step(f32, q, qd, T_aim, key, cap_q):
        cap = CaptureState(*[None] * len(CaptureState._fields))._replace(q=cap_q, qd=0.0 * cap_q)
        aim = noisbpp.StepAim(Tb, jnp.zeros(6), T_aim, jnp.zeros(6), jnp.asarray(0.5))
        box = noisbpp.config_box(p, n_g, cap, q, qd, T, 4.0 * T)
        u = sampling.step_draws(key, n_s, n_g, N, q.dtype)
        return noisbpp.choose_configuration(p, n_g, q, qd, T, aim, box, u, f32)

    both = jax.jit(lambda *a: (step(False, *a), step(True, *a)))
    for i in range(8):
        q = jnp.asarray(np.asarray(p.q0) + rng.uniform(-0.2, 0.2, N))
        qd = jnp.asarray(rng.uniform(-0.2, 0.2, N) * np.asarray(arm.qd_max))
        T_aim = kinematics.forward(arm, Tb, q + jnp.asarray(rng.uniform(-0.3, 0.3, N)))
        cap_q = q + jnp.asarray(rng.uniform(-0.3, 0.3, N))
        (q64, qs64, c64), (q32, qs32, c32) = both(q, qd, T_aim, jax.random.key(i), cap_q)
        assert c32.dtype == jnp.float64
        np.testing.assert_array_equal(np.asarray(qs32), np.asarray(qs64))
        c64, c32 = np.asarray(c64), np.asarray(c32)
        fin = np.isfinite(c64) & (c64 < 1e299)
        assert fin.sum() > n_s // 2  # not vacuous
        np.testing.assert_array_equal(np.isfinite(c32) & (c32 < 1e299), fin)
        np.testing.assert_allclose(c32[fin], c64[fin], rtol=1e-5)
        np.testing.assert_array_equal(np.asarray(q32), np.asarray(q64))
