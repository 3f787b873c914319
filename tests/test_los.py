"""LOS attitude: geometry, exact angular velocity against finite differences,
the near-parallel fallback, and the field-of-view margin."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxplan import los


def check_frame(R, r):
    R = np.asarray(R)
    np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-13)
    assert np.linalg.det(R) == pytest.approx(1.0, abs=1e-13)
    np.testing.assert_allclose(R[:, 0], -r / np.linalg.norm(r), atol=1e-14)


def test_frame_uses_orbit_normal_away_from_it():
    rng = np.random.default_rng(0)
    for _ in range(20):
        r = rng.normal(size=3) * 20
        xh = -r / np.linalg.norm(r)
        if abs(xh[2]) > np.cos(np.deg2rad(los.FALLBACK_DEG)):
            continue
        R = np.asarray(los.los_frame(jnp.asarray(r)))
        check_frame(R, r)
        z_ref = np.array([0, 0, 1.0]) - xh[2] * xh
        np.testing.assert_allclose(R[:, 2], z_ref / np.linalg.norm(z_ref), atol=1e-13)


def vee(W):
    return 0.5 * np.array([W[2, 1] - W[1, 2], W[0, 2] - W[2, 0], W[1, 0] - W[0, 1]])


@pytest.mark.parametrize(
    "r0,v",
    [
        ([10.0, -50.0, 5.0], [-0.1, 0.4, -0.05]),  # a typical approach
        ([0.5, -0.8, 10.0], [0.01, 0.02, 0.0]),  # inside the fallback cone
        ([3.0, 4.0, -9.0], [0.05, -0.1, 0.2]),
    ],
)
def test_omega_is_exact_derivative(r0, v):
    r0, v = np.asarray(r0), np.asarray(v)
    h = 1e-4
    for t in [0.0, 3.0, 10.0]:
        r = r0 + v * t
        R, w = los.los_attitude(jnp.asarray(r), jnp.asarray(v))
        check_frame(R, r)
        Rp = np.asarray(los.los_frame(jnp.asarray(r + v * h)))
        Rm = np.asarray(los.los_frame(jnp.asarray(r - v * h)))
        w_fd = vee((Rp - Rm) / (2 * h) @ np.asarray(R).T)
        np.testing.assert_allclose(np.asarray(w), w_fd, atol=1e-9)


@pytest.mark.parametrize(
    "r",
    [
        [0.0, 0.0, 10.0],  # chaser right above the target along the orbit normal
        [0.0, 0.0, -3.0],
        # One of the two directions left singular by the blend (hairy ball):
        list(-7.0 * np.array([0.0, np.sin(np.deg2rad(12.766109683)), np.cos(np.deg2rad(12.766109683))])),
    ],
)
def test_no_nan_at_singular_directions(r):
    r = jnp.asarray(r)
    R, w = los.los_attitude(r, jnp.asarray([0.01, 0.02, 0.03]))
    assert np.all(np.isfinite(np.asarray(R))) and np.all(np.isfinite(np.asarray(w)))
    np.testing.assert_allclose(np.asarray(R)[:, 0], -np.asarray(r) / np.linalg.norm(r), atol=1e-12)
    J = jax.jacfwd(los.los_frame)(r)
    assert np.all(np.isfinite(np.asarray(J)))


def test_pole_frame_is_the_along_track_fallback():
    R = np.asarray(los.los_frame(jnp.asarray([0.0, 0.0, 10.0])))
    check_frame(R, np.array([0.0, 0.0, 10.0]))
    np.testing.assert_allclose(R[:, 2], [0, 1, 0], atol=1e-14)


def test_fov_margin():
    r = jnp.asarray([0.0, -5.5, 0.0])
    R = los.los_frame(r)
    fov = np.deg2rad(60.0)
    m = float(los.fov_margin(R, r, 2.0, fov))
    np.testing.assert_allclose(m, np.deg2rad(30.0) - np.arcsin(2.0 / 5.5), rtol=1e-13)
    # Turn the boresight 10 deg off the LOS: the margin drops by 10 deg.
    c, s = np.cos(np.deg2rad(10)), np.sin(np.deg2rad(10))
    Rz = jnp.asarray([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])
    m2 = float(los.fov_margin(Rz @ R, r, 2.0, fov))
    np.testing.assert_allclose(m - m2, np.deg2rad(10.0), rtol=1e-10)
    # Inside the target's sphere the margin is negative.
    assert float(los.fov_margin(R, jnp.asarray([0.0, -1.0, 0.0]), 2.0, fov)) < 0


def test_vmap_equals_loop():
    rng = np.random.default_rng(4)
    r = jnp.asarray(rng.normal(size=(5, 3)) * 10)
    v = jnp.asarray(rng.normal(size=(5, 3)) * 0.1)
    Rb, wb = jax.vmap(los.los_attitude)(r, v)
    for i in range(5):
        R, w = los.los_attitude(r[i], v[i])
        np.testing.assert_allclose(Rb[i], R, rtol=1e-13, atol=1e-15)
        np.testing.assert_allclose(wb[i], w, rtol=1e-12, atol=1e-15)
