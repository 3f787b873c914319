"""Riccati solver against scipy's solve_continuous_are, and its implicit
gradient against finite differences."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy_care import solve_continuous_are

from jaxplan import cw, guidance, riccati

N_LEO = 1.06e-3
U_MAX = 0.01

# Compiled once per shape, instead of dispatched op by op (1.5 s a solve).
_care = jax.jit(riccati.solve_care)
_gain = jax.jit(riccati.lqr_gain)


def random_system(rng, n, m):
    A = rng.normal(size=(n, n))
    B = rng.normal(size=(n, m))
    C = rng.normal(size=(n, n))
    Q = C @ C.T + 1e-2 * np.eye(n)
    D = rng.normal(size=(m, m))
    R = D @ D.T + 0.1 * np.eye(m)
    return A, B, Q, R


@pytest.mark.parametrize("seed", range(8))
@pytest.mark.parametrize("nm", [(2, 1), (4, 2), (6, 3)])
def test_random_systems_match_scipy(seed, nm):
    rng = np.random.default_rng(seed)
    A, B, Q, R = random_system(rng, *nm)
    P = np.asarray(_care(A, B, Q, R))
    Ps = solve_continuous_are(A, B, Q, R)
    np.testing.assert_allclose(P, Ps, rtol=1e-9, atol=1e-9 * np.abs(Ps).max())
    # Properties: symmetric, PSD, closed loop Hurwitz.
    np.testing.assert_allclose(P, P.T, atol=1e-12 * np.abs(P).max())
    assert np.linalg.eigvalsh(P).min() > -1e-9 * np.abs(P).max()
    K = np.asarray(_gain(A, B, Q, R))
    np.testing.assert_allclose(K, np.linalg.solve(R, B.T @ Ps), rtol=1e-8, atol=1e-10)
    assert np.linalg.eigvals(A - B @ K).real.max() < 0


def test_uncontrollable_but_stabilisable():
    # A stable uncontrolled mode: stabilisable, not controllable.
    A = np.diag([-1.0, 0.5])
    B = np.array([[0.0], [1.0]])
    Q, R = np.eye(2), np.eye(1)
    np.testing.assert_allclose(
        np.asarray(riccati.solve_care(A, B, Q, R)), solve_continuous_are(A, B, Q, R), rtol=1e-10
    )


@pytest.mark.parametrize("d0", [30.0, 100.0])
def test_cw_with_seed_weights_over_distance(d0):
    """Eqs. (18)-(21) from d0 down to d_min."""
    A, B = cw.matrices(N_LEO)
    A, B = np.asarray(A), np.asarray(B)
    for d in np.geomspace(d0, 0.1, 12):
        alpha = (1 + np.log(d0 / d)) / d0  # eq. (20), written independently
        beta = (1 + np.exp(-d / d0)) * d  # eq. (21)
        Q, R = alpha * np.eye(6), beta / U_MAX**2 * np.eye(3)
        a, rho = guidance.weights(d, d0, U_MAX, 0.1)
        np.testing.assert_allclose([float(a), float(rho)], [alpha, beta / U_MAX**2], rtol=1e-14)
        P = np.asarray(_care(A, B, Q, R))
        Ps = solve_continuous_are(A, B, Q, R)
        np.testing.assert_allclose(P, Ps, rtol=1e-9, atol=1e-10 * np.abs(Ps).max())


def test_refine_care_warm_start_converges():
    A, B = cw.matrices(N_LEO)
    Q0, R0 = 0.02 * np.eye(6), 1e5 * np.eye(3)
    Q1, R1 = 0.03 * np.eye(6), 0.5e5 * np.eye(3)  # a 50% change in the weights
    P0 = riccati.solve_care(A, B, Q0, R0)
    P1 = np.asarray(riccati.refine_care(A, B, Q1, R1, P0, 4))
    Ps = solve_continuous_are(np.asarray(A), np.asarray(B), Q1, R1)
    np.testing.assert_allclose(P1, Ps, rtol=1e-9, atol=1e-9 * np.abs(Ps).max())


def test_gradient_matches_finite_differences():
    """Reverse-mode gradient, checked along random directions (symmetric ones
    for Q and R, which scipy requires) against central differences of scipy."""
    rng = np.random.default_rng(3)
    A, B, Q, R = random_system(rng, 4, 2)
    W = rng.normal(size=(4, 4))

    def f(A, B, Q, R):
        return jnp.sum(W * riccati.solve_care(A, B, Q, R))

    grads = jax.grad(f, argnums=(0, 1, 2, 3))(A, B, Q, R)
    h = 1e-6
    for _ in range(6):
        dirs = [rng.normal(size=x.shape) for x in (A, B, Q, R)]
        dirs[2] = dirs[2] + dirs[2].T
        dirs[3] = dirs[3] + dirs[3].T
        ad = sum(float(np.sum(np.asarray(g) * d)) for g, d in zip(grads, dirs, strict=True))
        plus = [x + h * d for x, d in zip((A, B, Q, R), dirs, strict=True)]
        minus = [x - h * d for x, d in zip((A, B, Q, R), dirs, strict=True)]
        fd = np.sum(W * (solve_continuous_are(*plus) - solve_continuous_are(*minus))) / (2 * h)
        np.testing.assert_allclose(ad, fd, rtol=1e-6)


def test_forward_mode_gain_derivative_in_distance():
    """d K / d d through the adaptive weights, forward mode vs central differences."""
    A, B = cw.matrices(N_LEO)

    def K_of_d(d):
        a, rho = guidance.weights(d, 50.0, U_MAX, 0.1)
        return riccati.lqr_gain(A, B, a * jnp.eye(6), rho * jnp.eye(3))

    d = 7.0
    _, dK = jax.jvp(K_of_d, (d,), (1.0,))
    h = 1e-4
    fd = (np.asarray(K_of_d(d + h)) - np.asarray(K_of_d(d - h))) / (2 * h)
    np.testing.assert_allclose(np.asarray(dK), fd, rtol=1e-6, atol=1e-9 * np.abs(fd).max())


def test_vmap_equals_loop():
    rng = np.random.default_rng(0)
    systems = [random_system(rng, 4, 2) for _ in range(5)]
    A, B, Q, R = (jnp.stack([s[i] for s in systems]) for i in range(4))
    Pb = jax.jit(jax.vmap(riccati.solve_care))(A, B, Q, R)
    for i in range(5):
        np.testing.assert_allclose(Pb[i], riccati.solve_care(A[i], B[i], Q[i], R[i]), rtol=1e-12)


def test_symmetric_lyapunov_solve_matches_scipy():
    """The 21-unknown symmetric solve against scipy's Bartels–Stewart."""
    from scipy.linalg import solve_continuous_lyapunov

    rng = np.random.default_rng(11)
    for _ in range(10):
        F = rng.normal(size=(6, 6)) - 4 * np.eye(6)  # Hurwitz
        C = rng.normal(size=(6, 6))
        C = C + C.T
        X = np.asarray(riccati.solve_lyapunov_sym(jnp.asarray(F), jnp.asarray(C)))
        # scipy solves A X + X Aᴴ = Q; ours is Fᵀ X + X F = C.
        ref = solve_continuous_lyapunov(F.T, C)
        np.testing.assert_allclose(X, ref, rtol=1e-10, atol=1e-12)
        np.testing.assert_allclose(X, X.T, atol=0)
