"""CW model against the closed-form state-transition matrix (Curtis, 4th ed.,
pp. 369-370) and an independent numerical ZOH integral."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy.integrate import quad_vec

from jaxplan import cw

N_LEO = 1.06e-3


def phi_closed_form(n, t):
    """CW state-transition matrix, x radial, y along track, z normal."""
    s, c = np.sin(n * t), np.cos(n * t)
    return np.array(
        [
            [4 - 3 * c, 0, 0, s / n, 2 * (1 - c) / n, 0],
            [6 * (s - n * t), 1, 0, -2 * (1 - c) / n, (4 * s - 3 * n * t) / n, 0],
            [0, 0, c, 0, 0, s / n],
            [3 * n * s, 0, 0, c, 2 * s, 0],
            [-6 * n * (1 - c), 0, 0, -2 * s, 4 * c - 3, 0],
            [0, 0, -n * s, 0, 0, c],
        ]
    )


def test_matrices_match_eq_11_12():
    A, B = cw.matrices(N_LEO)
    assert A.shape == (6, 6) and B.shape == (6, 3)
    x = np.array([1.0, 2.0, 3.0, 0.1, 0.2, 0.3])
    xd = np.asarray(A) @ x
    n = N_LEO
    # Eq. (9): xdd - 3n^2 x - 2n yd = 0, ydd + 2n xd = 0, zdd + n^2 z = 0.
    np.testing.assert_allclose(xd[3], 3 * n**2 * x[0] + 2 * n * x[4], rtol=1e-14)
    np.testing.assert_allclose(xd[4], -2 * n * x[3], rtol=1e-14)
    np.testing.assert_allclose(xd[5], -(n**2) * x[2], rtol=1e-14)
    np.testing.assert_array_equal(np.asarray(B), np.vstack([np.zeros((3, 3)), np.eye(3)]))


@pytest.mark.parametrize("dt", [0.1, 1.0, 60.0, 1000.0, 5926.0])
def test_discretize_equals_closed_form_stm(dt):
    Ad, _ = cw.discretize(N_LEO, dt)
    ref = phi_closed_form(N_LEO, dt)
    # Normwise relative accuracy: small entries near a full period are
    # differences of O(1) terms, so elementwise rtol would test cancellation.
    np.testing.assert_allclose(np.asarray(Ad), ref, rtol=0, atol=1e-12 * np.abs(ref).max())


@pytest.mark.parametrize("dt", [1.0, 30.0, 900.0])
def test_discretize_Bd_is_zoh_integral(dt):
    _, Bd = cw.discretize(N_LEO, dt)
    B = np.vstack([np.zeros((3, 3)), np.eye(3)])
    ref, _ = quad_vec(lambda s: phi_closed_form(N_LEO, dt - s) @ B, 0.0, dt, epsabs=1e-13, epsrel=1e-12)
    np.testing.assert_allclose(np.asarray(Bd), ref, rtol=1e-9, atol=1e-12)


def test_semigroup_and_bounded_orbit():
    n = N_LEO
    A1, _ = cw.discretize(n, 123.0)
    A2, _ = cw.discretize(n, 456.0)
    A12, _ = cw.discretize(n, 579.0)
    np.testing.assert_allclose(np.asarray(A1 @ A2), np.asarray(A12), rtol=1e-11, atol=1e-12)
    # ydot0 = -2 n x0 gives a closed relative orbit: back to the start after one period.
    x0 = np.array([10.0, 0.0, 3.0, 0.01, -2 * n * 10.0, 0.0])
    Ap, _ = cw.discretize(n, 2 * np.pi / n)
    np.testing.assert_allclose(np.asarray(Ap) @ x0, x0, atol=1e-8)


def test_discretize_vmap_equals_loop():
    ns = jnp.array([0.9e-3, 1.06e-3, 1.2e-3])
    dts = jnp.array([0.5, 1.0, 10.0])
    Ad, Bd = jax.vmap(cw.discretize)(ns, dts)
    for i in range(3):
        a, b = cw.discretize(ns[i], dts[i])
        np.testing.assert_allclose(Ad[i], a, rtol=1e-14, atol=1e-16)
        np.testing.assert_allclose(Bd[i], b, rtol=1e-14, atol=1e-16)
