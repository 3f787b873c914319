"""APF potential: jax.grad against an analytic gradient and finite differences."""

import jax
import jax.numpy as jnp
import numpy as np

from jaxplan import potential

C = np.array([4.0, 5.0, 3.0])
DHAT = np.array([0.0, -1.0, 0.0])
KP, KH = 1e-2, 1.0


def U_np(r):
    h = np.sum((r / C) ** 2) - 1
    return KP * (np.linalg.norm(r) - r @ DHAT) * np.exp(-abs(h) / (2 * KH))


def gradU_analytic(r):
    h = np.sum((r / C) ** 2) - 1
    g = np.linalg.norm(r) - r @ DHAT
    e = np.exp(-abs(h) / (2 * KH))
    dg = r / np.linalg.norm(r) - DHAT
    de = e * (-np.sign(h) / (2 * KH)) * 2 * r / C**2
    return KP * (dg * e + g * de)


def test_potential_value_and_gradient():
    rng = np.random.default_rng(0)
    for _ in range(50):
        r = rng.normal(size=3) * rng.uniform(1, 20)
        u = potential.apf_potential(jnp.asarray(r), DHAT, C, KP, KH)
        np.testing.assert_allclose(float(u), U_np(r), rtol=1e-13)
        a = np.asarray(potential.apf_accel(jnp.asarray(r), DHAT, C, KP, KH))
        np.testing.assert_allclose(a, -gradU_analytic(r), rtol=1e-10, atol=1e-16)
        h = 1e-6
        fd = np.array([(U_np(r + h * e) - U_np(r - h * e)) / (2 * h) for e in np.eye(3)])
        np.testing.assert_allclose(a, -fd, rtol=1e-5, atol=1e-10)


def test_corridor_is_a_minimum_and_origin_is_safe():
    for s in [1.0, 5.5, 30.0]:
        assert float(potential.apf_potential(jnp.asarray(s * DHAT), DHAT, C, KP, KH)) == 0.0
    np.testing.assert_allclose(
        np.asarray(potential.apf_accel(jnp.asarray(5.5 * DHAT), DHAT, C, KP, KH)), 0, atol=1e-18
    )
    g = jax.grad(potential.apf_potential)(jnp.zeros(3), DHAT, C, KP, KH)
    assert np.all(np.isfinite(np.asarray(g)))


def test_keep_out_h_sign():
    assert float(potential.keep_out_h(jnp.zeros(3), C)) == -1.0
    assert float(potential.keep_out_h(jnp.asarray([4.0, 0, 0]), C)) == 0.0
    assert float(potential.keep_out_h(jnp.asarray([0, 10.0, 0]), C)) == 3.0


def test_vmap_equals_loop():
    rng = np.random.default_rng(2)
    r = jnp.asarray(rng.normal(size=(6, 3)) * 8)
    ub = jax.vmap(potential.apf_potential, in_axes=(0, None, None, None, None))(r, DHAT, C, KP, KH)
    ab = jax.vmap(potential.apf_accel, in_axes=(0, None, None, None, None))(r, DHAT, C, KP, KH)
    for i in range(6):
        np.testing.assert_allclose(ub[i], potential.apf_potential(r[i], DHAT, C, KP, KH), rtol=1e-14)
        np.testing.assert_allclose(ab[i], potential.apf_accel(r[i], DHAT, C, KP, KH), rtol=1e-13, atol=1e-18)
