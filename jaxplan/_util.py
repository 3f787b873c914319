"""Small helpers shared by the batched entry points."""

from __future__ import annotations

import jax
import jax.numpy as jnp


def _strong(x):
    x = jnp.asarray(x)
    return jnp.asarray(x, dtype=x.dtype)


def strong_dtypes(tree):
    """Give every leaf an explicit (non-weak) dtype.

    A leaf made from a Python scalar (``jnp.full(n, 0.01)``) is weakly typed
    and would be a new signature for ``jit``, hence a recompile.
    """
    return jax.tree_util.tree_map(_strong, tree)
