"""jaxplan: batched capture planning for a free-flying space manipulator.

Models (pure JAX functions, SPEC §2): ``cw``, ``riccati``, ``attitude``,
``kinematics``, ``potential``, ``guidance``, ``los``, ``target``; the built-in
default scenario in ``scenario``.

float64 is the intended precision: call ``jaxplan.enable_x64()`` (the CLI and
the tests do) before creating any array.
"""

from __future__ import annotations

__version__ = "0.1.0"


def enable_x64() -> None:
    """Switch JAX to float64 (``jax_enable_x64``); call before making arrays."""
    import jax

    jax.config.update("jax_enable_x64", True)


from . import attitude, cw, guidance, kinematics, los, potential, riccati, scenario, target  # noqa: E402


def load(path):
    """The per-scenario table of a results file (pandas DataFrame); see ``sweep.load``."""
    from .sweep import load as _load

    return _load(path)


__all__ = [
    "attitude",
    "load",
    "cw",
    "enable_x64",
    "guidance",
    "kinematics",
    "los",
    "potential",
    "riccati",
    "scenario",
    "target",
]
