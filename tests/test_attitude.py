"""Attitude kinematics/dynamics against scipy's Rotation, the analytic
axisymmetric torque-free solution, and conservation laws."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.linalg import expm
from scipy.spatial.transform import Rotation

from jaxplan import attitude

quats = st.lists(st.floats(-1, 1, allow_nan=False), min_size=4, max_size=4).filter(
    lambda v: np.linalg.norm(v) > 0.1
)


def rot(axis, angle):
    """Active rotation matrix about a unit axis (Rodrigues, via expm)."""
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return expm(angle * k)


@settings(max_examples=30, deadline=None)
@given(quats)
def test_dcm_matches_scipy_rotation(qv):
    q = np.asarray(qv) / np.linalg.norm(qv)
    A = np.asarray(attitude.dcm(jnp.asarray(q)))
    # scipy's from_quat is scalar-last too; as_matrix() maps body -> reference,
    # so the attitude matrix (reference -> body) is its transpose.
    np.testing.assert_allclose(A, Rotation.from_quat(q).as_matrix().T, atol=1e-13)
    q_back = np.asarray(attitude.quat_from_dcm(jnp.asarray(A)))
    # q and -q are the same attitude.
    assert min(np.abs(q_back - q).max(), np.abs(q_back + q).max()) < 1e-12


def test_quat_rate_matches_dcm_kinematics():
    """A(q) from q̇ = ½Ξ(q)ω must obey Ȧ = −[ω×]A (ω in body axes)."""
    rng = np.random.default_rng(1)
    for _ in range(5):
        q = jnp.asarray(Rotation.random(random_state=rng).as_quat())
        w = jnp.asarray(rng.normal(size=3) * 0.1)
        h = 1e-6
        qd = attitude.quat_rate(q, w)
        Adot = (attitude.dcm(q + h * qd) - attitude.dcm(q - h * qd)) / (2 * h)
        wx = np.array([[0, -w[2], w[1]], [w[2], 0, -w[0]], [-w[1], w[0], 0]])
        np.testing.assert_allclose(np.asarray(Adot), -wx @ np.asarray(attitude.dcm(q)), atol=1e-9)


def test_euler_rate_closed_form():
    J = np.diag([150.0, 200.0, 250.0])
    w = np.array([0.01, -0.02, 0.03])
    I1, I2, I3 = np.diag(J)
    ref = np.array([(I2 - I3) / I1 * w[1] * w[2], (I3 - I1) / I2 * w[2] * w[0], (I1 - I2) / I3 * w[0] * w[1]])
    np.testing.assert_allclose(
        np.asarray(attitude.euler_rate(jnp.asarray(J), jnp.asarray(w))), ref, rtol=1e-13
    )


def axisymmetric_solution(I1, I3, A0, w0, t):
    """Exact torque-free motion for J = diag(I1, I1, I3).

    ω(t) = Rz(λt) ω0 with λ = (I3 − I1) ω3 / I1, and the attitude matrix
    A(t) = Rz(λt) A0 R_ĥ(−(‖H‖/I1) t), ĥ the inertial angular-momentum axis:
    a spin −λ about the body symmetry axis plus a precession ‖H‖/I1 about H.
    """
    lam = (I3 - I1) * w0[2] / I1
    H_i = A0.T @ (np.diag([I1, I1, I3]) @ w0)
    Hn = np.linalg.norm(H_i)
    Rz = rot(np.array([0, 0, 1.0]), lam * t)
    A = Rz @ A0 @ rot(H_i / Hn, -Hn / I1 * t)
    return A, Rz @ w0


@pytest.mark.parametrize("I1,I3", [(200.0, 300.0), (250.0, 120.0)])
def test_propagate_matches_axisymmetric_analytic(I1, I3):
    rng = np.random.default_rng(7)
    q0 = Rotation.random(random_state=rng).as_quat()
    w0 = np.array([0.02, -0.01, 0.04])
    dt, steps = 0.5, 2000
    J = np.diag([I1, I1, I3])
    qs, ws = attitude.propagate(jnp.asarray(J), jnp.asarray(q0), jnp.asarray(w0), dt, steps)
    assert qs.shape == (steps + 1, 4) and ws.shape == (steps + 1, 3)
    A0 = Rotation.from_quat(q0).as_matrix().T
    for k in [0, 1, 500, 1337, steps]:
        A_ref, w_ref = axisymmetric_solution(I1, I3, A0, w0, k * dt)
        np.testing.assert_allclose(np.asarray(attitude.dcm(qs[k])), A_ref, atol=1e-9)
        np.testing.assert_allclose(np.asarray(ws[k]), w_ref, atol=1e-11)


def test_triaxial_conserves_energy_and_momentum():
    J = np.diag([150.0, 200.0, 250.0])
    w0 = np.array([0.03, 0.05, 0.02])  # near the intermediate axis: a lively tumble
    q0 = Rotation.from_euler("xyz", [10, 20, 30], degrees=True).as_quat()
    qs, ws = attitude.propagate(jnp.asarray(J), jnp.asarray(q0), jnp.asarray(w0), 0.2, 5000)
    qs, ws = np.asarray(qs), np.asarray(ws)
    E = 0.5 * np.einsum("ti,ij,tj->t", ws, J, ws)
    # Angular momentum in inertial axes, h = A(q)ᵀ J ω, with A(q) from scipy
    # (scalar-last, as ours; its matrix maps body to inertial, so it is Aᵀ):
    # one call for the 5001 rows instead of 5001 eager dcm calls (25 s).
    H_i = np.einsum("tij,tj->ti", Rotation.from_quat(qs).as_matrix(), ws @ J.T)
    np.testing.assert_allclose(E, E[0], rtol=1e-10)
    np.testing.assert_allclose(H_i, np.broadcast_to(H_i[0], H_i.shape), atol=1e-10 * np.linalg.norm(H_i[0]))
    np.testing.assert_allclose(np.linalg.norm(qs, axis=1), 1.0, atol=1e-14)
    # The tumble really moved (the check is not vacuous).
    assert np.abs(ws - w0).max() > 0.02


def test_propagate_vmap_equals_loop():
    rng = np.random.default_rng(2)
    J = jnp.asarray(np.stack([np.diag(rng.uniform(100, 300, 3)) for _ in range(4)]))
    q0 = jnp.asarray(Rotation.random(4, random_state=rng).as_quat())
    w0 = jnp.asarray(rng.normal(size=(4, 3)) * 0.03)
    f = jax.jit(jax.vmap(attitude.propagate, in_axes=(0, 0, 0, None, None)), static_argnums=4)
    qb, wb = f(J, q0, w0, 0.5, 50)
    for i in range(4):
        q, w = attitude.propagate(J[i], q0[i], w0[i], 0.5, 50)
        np.testing.assert_allclose(qb[i], q, rtol=1e-12, atol=1e-14)
        np.testing.assert_allclose(wb[i], w, rtol=1e-12, atol=1e-14)
