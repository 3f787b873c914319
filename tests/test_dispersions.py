"""Dispersions: each distribution against its closed-form law (scipy KS tests),
and the key scheme of SPEC §3.2."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy import stats

from jaxplan import dispersions as disp

N = 4000


def _draws(spec, shape, n=N, seed=0):
    d = disp.parse("k", spec, np.zeros(shape))
    keys = jax.random.split(jax.random.key(seed), n)
    return np.asarray(jax.vmap(lambda k: disp.draw(d, k, shape))(keys))


def test_shell_is_uniform_in_volume_and_direction():
    x = _draws({"dist": "shell", "radius": [30.0, 100.0]}, (3,))
    r = np.linalg.norm(x, axis=1)
    assert r.min() >= 30.0 and r.max() <= 100.0
    # Uniform in volume: P(R <= r) = (r^3 - a^3)/(b^3 - a^3).
    cdf = lambda r: (r**3 - 30.0**3) / (100.0**3 - 30.0**3)  # noqa: E731
    assert stats.kstest(r, cdf).pvalue > 1e-3
    # Uniform direction: each coordinate of the unit vector is U(-1, 1) (Archimedes).
    for i in range(3):
        assert stats.kstest(x[:, i] / r, stats.uniform(-1, 2).cdf).pvalue > 1e-3


def test_direction_has_uniform_norm_and_direction():
    x = _draws({"dist": "direction", "norm": [0.0087, 0.047]}, (3,))
    n = np.linalg.norm(x, axis=1)
    assert stats.kstest(n, stats.uniform(0.0087, 0.047 - 0.0087).cdf).pvalue > 1e-3
    assert stats.kstest(x[:, 2] / n, stats.uniform(-1, 2).cdf).pvalue > 1e-3


def test_rotation_is_haar_uniform():
    q = _draws({"dist": "rotation"}, (4,))
    np.testing.assert_allclose(np.linalg.norm(q, axis=1), 1.0, atol=1e-12)
    # The rotation angle of a uniform rotation has CDF (θ - sin θ)/π on [0, π].
    theta = 2 * np.arccos(np.clip(np.abs(q[:, 3]), 0, 1))
    assert stats.kstest(theta, lambda t: (t - np.sin(t)) / np.pi).pvalue > 1e-3
    # And the image of a fixed axis is uniform on the sphere (scipy as the reference for the convention).
    from scipy.spatial.transform import Rotation

    z = Rotation.from_quat(q).apply([0.0, 0.0, 1.0])
    assert stats.kstest(z[:, 0], stats.uniform(-1, 2).cdf).pvalue > 1e-3


def test_uniform_and_normal_per_component():
    u = _draws({"dist": "uniform", "low": [120, 170, 220], "high": [180, 230, 280]}, (3,))
    for i, (lo, hi) in enumerate([(120, 180), (170, 230), (220, 280)]):
        assert stats.kstest(u[:, i], stats.uniform(lo, hi - lo).cdf).pvalue > 1e-3
    g = _draws({"dist": "normal", "mean": [0.0, 1.0, 2.0], "std": 0.01}, (3,))
    for i in range(3):
        assert stats.kstest(g[:, i], stats.norm(float(i), 0.01).cdf).pvalue > 1e-3
    s = _draws({"dist": "uniform", "low": 1.0, "high": 2.0}, ())
    assert s.shape == (N,) and s.min() >= 1.0 and s.max() <= 2.0


def test_keys_are_per_scenario_and_per_name():
    k = disp.scenario_key(5, 2, 7)
    assert jnp.array_equal(
        jax.random.key_data(k),
        jax.random.key_data(jax.random.fold_in(jax.random.fold_in(jax.random.key(5), 2), 7)),
    )
    ka, kb = disp.dispersion_key(k, "chaser.r0"), disp.dispersion_key(k, "target.q0")
    assert not jnp.array_equal(jax.random.key_data(ka), jax.random.key_data(kb))
    assert not jnp.array_equal(jax.random.key_data(disp.planner_key(k)), jax.random.key_data(ka))
    assert not jnp.array_equal(
        jax.random.key_data(disp.scenario_key(5, 2, 8)), jax.random.key_data(disp.scenario_key(5, 3, 7))
    )


@pytest.mark.parametrize(
    "spec,shape,match",
    [
        ({"dist": "shell", "radius": [1, 2]}, (4,), "3-vector"),
        ({"dist": "rotation"}, (3,), "quaternion"),
        ({"dist": "uniform", "low": [0, 0], "high": [1, 1]}, (3,), "shape"),
        ({"dist": "normal", "mean": 0, "std": -1}, (), "must be >= 0"),
        ({"dist": "uniform", "low": 0}, (), "missing"),
        ({"dist": "uniform", "low": 0, "high": 1, "mode": 2}, (), "unknown parameter"),
        ({"dist": "direction", "norm": [1, "a"]}, (3,), "numbers"),
        ("shell", (3,), "mapping"),
    ],
)
def test_bad_specs_name_the_key(spec, shape, match):
    with pytest.raises(disp.DispersionError, match=match) as e:
        disp.parse("dispersions.x", spec, np.zeros(shape))
    assert e.value.key.startswith("dispersions.x")
