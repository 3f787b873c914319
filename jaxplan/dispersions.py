"""Random dispersions of scenario keys (SPEC §3.1), drawn with ``jax.random``.

Each entry of a campaign's ``dispersions`` maps a dotted scenario key to a
distribution; the drawn value replaces the base value:

- ``{dist: uniform, low: L, high: H}``: each component uniform in [L, H]
  (L, H scalars or of the key's shape);
- ``{dist: normal, mean: M, std: S}``: each component normal;
- ``{dist: shell, radius: [r_lo, r_hi]}``: a 3-vector uniform in the volume
  of a spherical shell (radius³ uniform, direction uniform);
- ``{dist: direction, norm: [n_lo, n_hi]}``: a 3-vector of uniformly random
  direction and norm uniform in [n_lo, n_hi];
- ``{dist: rotation}``: a uniformly random attitude quaternion
  (scalar-last; Shoemake's method), for a 4-component key.

Keys. Scenario ``s`` of grid point ``g`` uses
``k = fold_in(fold_in(key(seed), g), s)``; the planner's sampling uses
``fold_in(k, 0)`` and the dispersion of key ``name`` uses
``fold_in(fold_in(k, 1), crc32(name))``, so that adding a dispersion does not
change the other draws, and no draw depends on the chunk, the worker or the
order of the keys in the file.
"""

from __future__ import annotations

import zlib
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from ._numbers import NotANumber, as_array

__all__ = [
    "Dispersion",
    "DispersionError",
    "DISTRIBUTIONS",
    "parse",
    "draw",
    "scenario_key",
    "planner_key",
    "dispersion_key",
]

DISTRIBUTIONS = {
    "uniform": ("low", "high"),
    "normal": ("mean", "std"),
    "shell": ("radius",),
    "direction": ("norm",),
    "rotation": (),
}


class Dispersion(NamedTuple):
    """A parsed distribution: its name and its parameters as float arrays."""

    dist: str
    args: tuple  # arrays, in the order of DISTRIBUTIONS[dist]


class DispersionError(ValueError):
    """``(key, value, why)``: which entry of ``dispersions`` is wrong."""

    def __init__(self, key: str, value: Any, why: str):
        self.key, self.value, self.why = key, value, why
        super().__init__(f"{key} = {value!r}: {why}")


def _array(key, value, ndim: int = 2):
    """A parameter as an array: a number or a list up to depth 2, or up to
    the key's own depth ``ndim`` (a stack of matrices: arm.link_inertia)."""
    try:
        return as_array(value)
    except NotANumber as e:
        if ndim > 2:
            try:
                return as_array(value, ndim)
            except NotANumber:
                pass
        raise DispersionError(key, value, str(e)) from None


def parse(key: str, spec: Any, base: np.ndarray) -> Dispersion:
    """Check one ``dispersions`` entry against the base value's shape.

    ``key`` is the dotted prefix used in messages (``dispersions.<scenario key>``).
    """
    if not isinstance(spec, dict) or "dist" not in spec:
        raise DispersionError(
            key, spec, "expected a mapping with 'dist' (one of " + ", ".join(DISTRIBUTIONS) + ")"
        )
    dist = spec["dist"]
    if not isinstance(dist, str) or dist not in DISTRIBUTIONS:
        raise DispersionError(f"{key}.dist", dist, "unknown distribution; one of " + ", ".join(DISTRIBUTIONS))
    names = DISTRIBUTIONS[dist]
    for k in spec:
        if k != "dist" and k not in names:
            raise DispersionError(
                f"{key}.{k}", spec[k], f"unknown parameter of '{dist}'; expected {list(names)}"
            )
    for k in names:
        if k not in spec:
            raise DispersionError(f"{key}.{k}", None, f"missing parameter of '{dist}'")
    args = tuple(_array(f"{key}.{k}", spec[k], base.ndim) for k in names)
    shape = base.shape
    if dist in ("uniform", "normal"):
        for k, arr in zip(names, args, strict=True):
            try:
                np.broadcast_to(arr, shape)
            except ValueError:
                raise DispersionError(
                    f"{key}.{k}", spec[k], f"does not match the key's shape {shape}"
                ) from None
        if dist == "uniform" and np.any(args[0] > args[1]):
            raise DispersionError(f"{key}.low", spec["low"], f"must be <= high = {spec['high']}")
        if dist == "normal" and np.any(args[1] < 0):
            raise DispersionError(f"{key}.std", spec["std"], "must be >= 0")
    elif dist in ("shell", "direction"):
        if shape != (3,):
            raise DispersionError(key, spec, f"'{dist}' draws a 3-vector; this key has shape {shape}")
        (rng,) = args
        k = names[0]
        if rng.shape != (2,) or not 0 <= rng[0] <= rng[1]:
            raise DispersionError(f"{key}.{k}", spec[k], "expected [low, high] with 0 <= low <= high")
    elif dist == "rotation" and shape != (4,):
        raise DispersionError(key, spec, f"'rotation' draws a quaternion; this key has shape {shape}")
    return Dispersion(dist, args)


def _unit_vector(key, dtype):
    v = jax.random.normal(key, (3,), dtype=dtype)
    return v / jnp.linalg.norm(v)


def draw(d: Dispersion, key, shape, dtype=jnp.float64):
    """One draw of ``d`` (pure; jit/vmap-able) of the key's ``shape``."""
    args = [jnp.asarray(a, dtype) for a in d.args]
    if d.dist == "uniform":
        lo, hi = (jnp.broadcast_to(a, shape) for a in args)
        return lo + (hi - lo) * jax.random.uniform(key, shape, dtype=dtype)
    if d.dist == "normal":
        mean, std = (jnp.broadcast_to(a, shape) for a in args)
        return mean + std * jax.random.normal(key, shape, dtype=dtype)
    if d.dist == "shell":
        k1, k2 = jax.random.split(key)
        lo, hi = args[0][0], args[0][1]
        u = jax.random.uniform(k2, (), dtype=dtype)
        r = (lo**3 + u * (hi**3 - lo**3)) ** (1.0 / 3.0)
        return r * _unit_vector(k1, dtype)
    if d.dist == "direction":
        k1, k2 = jax.random.split(key)
        lo, hi = args[0][0], args[0][1]
        return (lo + (hi - lo) * jax.random.uniform(k2, (), dtype=dtype)) * _unit_vector(k1, dtype)
    if d.dist == "rotation":
        # Shoemake (1992): uniform on SO(3) from three uniforms.
        u1, u2, u3 = jax.random.uniform(key, (3,), dtype=dtype)
        a, b = jnp.sqrt(1.0 - u1), jnp.sqrt(u1)
        t2, t3 = 2.0 * jnp.pi * u2, 2.0 * jnp.pi * u3
        q = jnp.stack([a * jnp.sin(t2), a * jnp.cos(t2), b * jnp.sin(t3), b * jnp.cos(t3)])
        return q * jnp.where(q[3] < 0, -1.0, 1.0)  # scalar part >= 0 (same rotation)
    raise ValueError(d.dist)  # pragma: no cover


# The scenario's and each dispersion's key are held apart from their users
# (``optimization_barrier``): otherwise XLA fuses the threefry hashes of a
# key into each draw that reads it, a copy per draw (7% of the smoke
# program's fused instructions, issue 24). Integer hashes: the same bits.


def scenario_key(seed: int, g, s):
    """``fold_in(fold_in(key(seed), g), s)`` (SPEC §3.2)."""
    return jax.lax.optimization_barrier(jax.random.fold_in(jax.random.fold_in(jax.random.key(seed), g), s))


def planner_key(k):
    return jax.random.fold_in(k, 0)


def dispersion_key(k, name: str):
    k = jax.random.fold_in(jax.random.fold_in(k, 1), zlib.crc32(name.encode()) & 0x7FFFFFFF)
    return jax.lax.optimization_barrier(k)


def scenario_draws(seed: int, dispersions, base: dict, g, sid):
    """Scenario ``sid`` of grid point ``g``: ``(values, drawn, key)``, the
    program ``values`` (``base`` with each dispersed key drawn), the
    ``drawn`` ones alone and the scenario's key (SPEC §3.2). ``dispersions``
    is the campaign's ``{key: Dispersion}``, drawn in its order. The one
    place the draws are made: the sweep's program, ``jaxplan.sensitivity``
    and the benchmarks that rebuild a scenario all call it, so a scenario
    is the same everywhere. jit- and vmap-able in ``g`` and ``sid``."""
    k = scenario_key(seed, g, sid)
    v = dict(base)
    drawn = {}
    for name, d in dispersions.items():
        x = draw(d, dispersion_key(k, name), base[name].shape, base[name].dtype)
        v[name] = x
        drawn[name] = x
    return v, drawn, k
