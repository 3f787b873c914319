"""Forward kinematics against a plain NumPy implementation written from the DH
definition; the Jacobian against finite differences of FK."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy.linalg import expm
from scipy.spatial.transform import Rotation

from jaxplan import kinematics
from jaxplan.scenario import default_scenario, make_arm


def np_dh(theta, d, a, alpha):
    """Rz(θ)·Tz(d)·Tx(a)·Rx(α), composed from elementary transforms."""
    Rz = np.eye(4)
    Rz[:2, :2] = [[np.cos(theta), -np.sin(theta)], [np.sin(theta), np.cos(theta)]]
    Tz = np.eye(4)
    Tz[2, 3] = d
    Tx = np.eye(4)
    Tx[0, 3] = a
    Rx = np.eye(4)
    Rx[1:3, 1:3] = [[np.cos(alpha), -np.sin(alpha)], [np.sin(alpha), np.cos(alpha)]]
    return Rz @ Tz @ Tx @ Rx


def np_forward(arm, T_base, q):
    T = np.asarray(T_base) @ np.asarray(arm.T_mount)
    for i in range(len(q)):
        T = T @ np_dh(
            q[i] + float(arm.theta_offset[i]), float(arm.d[i]), float(arm.a[i]), float(arm.alpha[i])
        )
    return T @ np.asarray(arm.T_tool)


def random_pose(rng):
    T = np.eye(4)
    T[:3, :3] = Rotation.random(random_state=rng).as_matrix()
    T[:3, 3] = rng.normal(size=3) * 5
    return T


def random_arm(rng, n):
    return kinematics.Arm(
        d=jnp.asarray(rng.uniform(-0.5, 0.5, n)),
        a=jnp.asarray(rng.uniform(0, 1.0, n)),
        alpha=jnp.asarray(rng.uniform(-np.pi, np.pi, n)),
        theta_offset=jnp.asarray(rng.uniform(-np.pi, np.pi, n)),
        T_mount=jnp.asarray(random_pose(rng)),
        T_tool=jnp.asarray(random_pose(rng)),
        q_min=-jnp.ones(n) * 3,
        q_max=jnp.ones(n) * 3,
        qd_max=jnp.ones(n),
        qdd_max=jnp.ones(n),
    )


ARM = make_arm(default_scenario())


@pytest.mark.parametrize("n", [6, 7])
def test_forward_matches_numpy_dh(n):
    rng = np.random.default_rng(n)
    for _ in range(5):
        arm = random_arm(rng, n)
        Tb = random_pose(rng)
        q = rng.uniform(-3, 3, n)
        np.testing.assert_allclose(
            np.asarray(kinematics.forward(arm, jnp.asarray(Tb), jnp.asarray(q))),
            np_forward(arm, Tb, q),
            atol=1e-12,
        )


def test_default_arm_forward_matches_numpy():
    rng = np.random.default_rng(0)
    for _ in range(5):
        q = rng.uniform(ARM.q_min, ARM.q_max)
        Tb = random_pose(rng)
        np.testing.assert_allclose(
            np.asarray(kinematics.forward(ARM, Tb, q)), np_forward(ARM, Tb, q), atol=1e-12
        )


def vee(W):
    return np.array([W[2, 1], W[0, 2], W[1, 0]])


@pytest.mark.parametrize("arm_kind", ["default", "random"])
def test_jacobian_matches_finite_differences(arm_kind):
    rng = np.random.default_rng(11)
    arm = ARM if arm_kind == "default" else random_arm(rng, 6)
    n = arm.n_joints
    Tb = random_pose(rng)
    q = rng.uniform(-2, 2, n)
    J = np.asarray(kinematics.jacobian(arm, jnp.asarray(Tb), jnp.asarray(q)))
    assert J.shape == (6, 6 + n)
    h = 1e-6

    def twist(Tp, Tm):
        v = (Tp[:3, 3] - Tm[:3, 3]) / (2 * h)
        Rdot = (Tp[:3, :3] - Tm[:3, :3]) / (2 * h)
        return np.concatenate([v, vee(Rdot @ np_forward(arm, Tb, q)[:3, :3].T)])

    cols = []
    for k in range(3):  # base translation in LVLH
        dT = np.eye(4)
        dT[k, 3] = h
        cols.append(twist(np_forward(arm, dT @ Tb, q), np_forward(arm, np.linalg.inv(dT) @ Tb, q)))
    for k in range(3):  # base rotation about the LVLH axis k, through the base CoM
        e = np.zeros(3)
        e[k] = 1.0
        K = np.array([[0, -e[2], e[1]], [e[2], 0, -e[0]], [-e[1], e[0], 0]])

        def rotated(s, K=K):
            T = Tb.copy()
            T[:3, :3] = expm(s * K) @ Tb[:3, :3]
            return T

        cols.append(twist(np_forward(arm, rotated(h), q), np_forward(arm, rotated(-h), q)))
    for i in range(n):
        dq = np.zeros(n)
        dq[i] = h
        cols.append(twist(np_forward(arm, Tb, q + dq), np_forward(arm, Tb, q - dq)))
    np.testing.assert_allclose(J, np.stack(cols, axis=1), atol=1e-8)


def test_manipulability_is_yoshikawa_and_base_invariant():
    rng = np.random.default_rng(5)
    q = rng.uniform(-2, 2, 7)
    Jm = np.asarray(kinematics.jacobian(ARM, jnp.asarray(random_pose(rng)), jnp.asarray(q)))[:, 6:]
    w = float(kinematics.manipulability(ARM, jnp.asarray(q)))
    np.testing.assert_allclose(w, np.prod(np.linalg.svd(Jm, compute_uv=False)), rtol=1e-10)


def test_manipulability_zero_and_finite_gradient_at_singularity():
    # Straight elbow (q4 = 0) with aligned shoulder/wrist: a singular S-R-S arm.
    q = jnp.zeros(7)
    w, g = jax.value_and_grad(lambda q: kinematics.manipulability(ARM, q))(q)
    assert float(w) < 1e-6
    assert np.all(np.isfinite(np.asarray(g)))


@pytest.mark.parametrize("n", [1, 2, 3, 5, 6])
def test_division_free_determinant_against_numpy(n):
    """``_det_spd_lists`` (division-free elimination) against NumPy's LU
    determinant on random SPD matrices (n ≤ 6, as the manipulability uses
    it) with eigenvalues anywhere in [1e-8, 1e8], graded and
    near-singular ones included; exactly rank-deficient ones give 0."""
    rng = np.random.default_rng(100 + n)
    for lo, hi in ((1e-8, 1e-8), (1e-8, 1e-4), (1e-4, 1.0), (1.0, 1.0), (1e-8, 1.0), (1e4, 1e8), (1e8, 1e8)):
        for _ in range(4):
            U = np.linalg.qr(rng.standard_normal((n, n)))[0]
            M = (U * rng.permutation(np.geomspace(hi, lo, n))) @ U.T
            M = 0.5 * (M + M.T)
            rows = [[jnp.asarray(M[i, j]) for j in range(n)] for i in range(n)]
            det = float(kinematics._det_spd_lists(rows))
            # NumPy's own error grows with the condition number hi/lo
            np.testing.assert_allclose(det, np.linalg.det(M), rtol=1e-13 * max(1.0, hi / lo) + 1e-12)
            # the array entry point too, against the same reference
            det_a = float(kinematics._det_spd(jnp.asarray(M)))
            np.testing.assert_allclose(det_a, np.linalg.det(M), rtol=1e-13 * max(1.0, hi / lo) + 1e-12)
    if n > 1:
        A = rng.standard_normal((n, n - 1))
        assert float(kinematics._det_spd(jnp.asarray(A @ A.T))) == 0.0


def test_vmap_equals_loop():
    rng = np.random.default_rng(9)
    qs = jnp.asarray(rng.uniform(-2, 2, (6, 7)))
    Tbs = jnp.asarray(np.stack([random_pose(rng) for _ in range(6)]))
    Tb_v = jax.vmap(kinematics.forward, in_axes=(None, 0, 0))(ARM, Tbs, qs)
    J_v = jax.vmap(kinematics.jacobian, in_axes=(None, 0, 0))(ARM, Tbs, qs)
    w_v = jax.vmap(kinematics.manipulability, in_axes=(None, 0))(ARM, qs)
    for i in range(6):
        np.testing.assert_allclose(Tb_v[i], kinematics.forward(ARM, Tbs[i], qs[i]), rtol=1e-13, atol=1e-14)
        np.testing.assert_allclose(J_v[i], kinematics.jacobian(ARM, Tbs[i], qs[i]), rtol=1e-13, atol=1e-14)
        np.testing.assert_allclose(w_v[i], kinematics.manipulability(ARM, qs[i]), rtol=1e-12)


def test_frames_soa_matches_link_frames_and_manipulability():
    """The structure-of-arrays kinematics of the sample clouds against the
    per-configuration form, on a rotated, offset base and 64 random q."""
    arm = make_arm(default_scenario())
    Tb = np.eye(4)
    Tb[:3, :3] = Rotation.from_rotvec([0.3, -0.2, 0.5]).as_matrix()
    Tb[:3, 3] = [1.0, -2.0, 3.0]
    Tb = jnp.asarray(Tb)
    q = jax.random.uniform(jax.random.key(3), (64, 7), minval=-2.5, maxval=2.5, dtype=jnp.float64)
    o, z, R_ee, p_ee = kinematics.frames_soa(arm, Tb, q.T)
    frames, T_ee = jax.vmap(lambda qq: kinematics.link_frames(arm, Tb, qq))(q)
    np.testing.assert_allclose(np.moveaxis(np.array(o), -1, 0), frames[:, :, :3, 3], atol=1e-13)
    np.testing.assert_allclose(np.moveaxis(np.array(z), -1, 0), frames[:, :-1, :3, 2], atol=1e-13)
    np.testing.assert_allclose(np.moveaxis(np.array(R_ee), -1, 0), T_ee[:, :3, :3], atol=1e-13)
    np.testing.assert_allclose(np.array(p_ee).T, T_ee[:, :3, 3], atol=1e-13)
    w = kinematics.manipulability_soa(o, z, p_ee)
    w_ref = jax.vmap(lambda qq: kinematics.manipulability(arm, qq))(q)
    np.testing.assert_allclose(w, w_ref, rtol=1e-10, atol=1e-14)


@pytest.mark.parametrize("dtype, span, ulps", [(np.float64, 2.0**20, 2.0), (np.float32, 64.0, 2.0)])
def test_sincos_within_two_ulp_of_numpy(dtype, span, ulps):
    """The arithmetic sin/cos of the sample-cloud FK against NumPy's libm,
    evaluated in float64 on the same inputs, in units of the last place,
    over several ranges (the quadrant boundaries and large arguments)."""
    from jaxplan._util import sincos

    rng = np.random.default_rng(5)
    edges = (np.pi / 4) * np.arange(-40, 41)  # every octant boundary in ±10π
    for r in (1.0, 4.0, 40.0, span):
        x = np.concatenate([rng.uniform(-r, r, 100_000), edges[np.abs(edges) <= r]]).astype(dtype)
        s, c = (np.asarray(v, np.float64) for v in jax.jit(sincos)(jnp.asarray(x)))
        x64 = x.astype(np.float64)
        for got, ref in ((s, np.sin(x64)), (c, np.cos(x64))):
            ulp = np.spacing(np.abs(ref).astype(dtype)).astype(np.float64)
            assert np.max(np.abs(got - ref) / ulp) <= ulps, (r, np.max(np.abs(got - ref) / ulp))


def test_importing_jaxplan_leaves_the_random_draws_unchanged():
    """jaxplan swaps the CPU lowering of threefry for the unrolled one
    (``_util.unroll_threefry_on_cpu``): the draws must be bit-identical to
    those of a process that never imports jaxplan."""
    import subprocess
    import sys

    draws = (
        "lambda k: (jax.random.uniform(k, (64, 7)), jax.random.normal(k, (33,), 'float32'),"
        " jax.random.bits(jax.random.split(k)[1], (5, 3)))"
    )
    code = (
        "import jax, numpy as np\n"
        "jax.config.update('jax_enable_x64', True)\n"
        f"f = jax.jit(jax.vmap({draws}))\n"
        "out = f(jax.random.split(jax.random.key(11), 3))\n"
        "flat = np.concatenate([np.ravel(np.asarray(x, np.float64)) for x in out])\n"
        "import sys; sys.stdout.buffer.write(flat.tobytes())\n"
    )
    ref = np.frombuffer(subprocess.run([sys.executable, "-c", code], capture_output=True, check=True).stdout)
    from jaxplan._util import unroll_threefry_on_cpu

    assert unroll_threefry_on_cpu()
    out = jax.jit(jax.vmap(eval(draws)))(jax.random.split(jax.random.key(11), 3))
    got = np.concatenate([np.ravel(np.asarray(x, np.float64)) for x in out])
    assert got.size == 3 * (64 * 7 + 33 + 15)
    np.testing.assert_array_equal(got, ref)
