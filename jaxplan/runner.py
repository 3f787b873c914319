"""Running scenarios: the layer between the pure models and the CLI."""

from __future__ import annotations

import jax

from . import planner
from .scenario import Scenario, plan_inputs

__all__ = ["plan_scenario", "failure_names"]

_plan = jax.jit(planner.plan_with_guidance, static_argnums=2)


def plan_scenario(s: Scenario, seed: int = 0):
    """Plan one scenario with the key ``key(seed)``.

    Returns ``(outcome, guidance_result)``: the ``planner.Outcome`` and, for
    plotting, the guidance trajectory of the same scenario.
    """
    params, static = plan_inputs(s)
    return _plan(params, jax.random.key(seed), static)


def failure_names(bits: int) -> list[str]:
    """Names of the failure modes set in a bitmask."""
    return [name for name, (b, _) in planner.FAILURE_MODES.items() if int(bits) & b]
