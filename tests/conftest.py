"""Tests run in float64 (SPEC §1): x64 is enabled before any array exists.

Implicit rank promotion raises, so an accidental broadcast in a model fails
a test instead of silently computing something else.
"""

import jax

import jaxplan  # noqa: F401  (first: it sets XLA's CPU flags before the backend starts)

jax.config.update("jax_enable_x64", True)
jax.config.update("jax_numpy_rank_promotion", "raise")

# The CLI turns on the persistent compilation cache in the user's cache
# directory; tests keep out of it (tests/test_cache.py points it elsewhere).
import os  # noqa: E402

os.environ.setdefault("JAXPLAN_NO_CACHE", "1")
