"""Tests run in float64 (SPEC §1): x64 is enabled before any array exists."""

import jax

jax.config.update("jax_enable_x64", True)
