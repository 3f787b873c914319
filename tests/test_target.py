"""Grasp-frame motion against finite differences of the propagated target."""

import jax
import jax.numpy as jnp
import numpy as np
from scipy.spatial.transform import Rotation

from jaxplan import attitude, target
from jaxplan.scenario import default_scenario


def test_grasp_velocity_and_rate_match_finite_differences():
    s = default_scenario().target
    J = jnp.asarray(s.inertia)
    q0 = jnp.asarray(Rotation.from_euler("zyx", [30, -20, 50], degrees=True).as_quat())
    w0 = jnp.asarray([0.02, -0.03, 0.035])
    p_gr, R_gr = jnp.asarray(s.grasp_position), jnp.asarray(s.grasp_rotation)
    h = 1e-3
    qs, ws = attitude.propagate(J, q0, w0, h, 2)
    g = [target.grasp_state(qs[k], ws[k], p_gr, R_gr) for k in range(3)]
    v_fd = (np.asarray(g[2].T[:3, 3]) - np.asarray(g[0].T[:3, 3])) / (2 * h)
    np.testing.assert_allclose(np.asarray(g[1].v), v_fd, atol=1e-9)
    Rdot = (np.asarray(g[2].T[:3, :3]) - np.asarray(g[0].T[:3, :3])) / (2 * h)
    W = Rdot @ np.asarray(g[1].T[:3, :3]).T
    w_fd = 0.5 * np.array([W[2, 1] - W[1, 2], W[0, 2] - W[2, 0], W[1, 0] - W[0, 1]])
    np.testing.assert_allclose(np.asarray(g[1].omega), w_fd, atol=1e-9)
    # Position: r_gr = A(q)^T p_gr, independently via scipy.
    np.testing.assert_allclose(
        np.asarray(g[0].T[:3, 3]), Rotation.from_quat(np.array(q0)).apply(np.array(p_gr)), atol=1e-13
    )


def test_vmap_equals_loop():
    s = default_scenario().target
    q = jnp.asarray(Rotation.random(4, random_state=1).as_quat())
    w = jnp.asarray(np.random.default_rng(1).normal(size=(4, 3)) * 0.03)
    p_gr, R_gr = jnp.asarray(s.grasp_position), jnp.asarray(s.grasp_rotation)
    gb = jax.vmap(target.grasp_state, in_axes=(0, 0, None, None))(q, w, p_gr, R_gr)
    for i in range(4):
        gi = target.grasp_state(q[i], w[i], p_gr, R_gr)
        for a, b in zip(gb, gi, strict=True):
            np.testing.assert_allclose(a[i], b, rtol=1e-13, atol=1e-15)
