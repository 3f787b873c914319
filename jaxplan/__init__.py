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


def use_all_cores() -> int:
    """One JAX CPU device per core (``jax_num_cpu_devices``), so that a
    sweep splits each batch's scenario axis over the cores: 25% more
    scenarios/s than one device with XLA's intra-op threads on the 2-core
    machine (``benchmarks/scaling.py``, issue 6). ``JAXPLAN_DEVICES=N``
    sets the count instead (1: no split). Call before any array is made
    (a no-op once the backend is up). Returns the count asked for."""
    import os

    import jax

    n = int(os.environ.get("JAXPLAN_DEVICES") or os.cpu_count() or 1)
    try:
        jax.config.update("jax_num_cpu_devices", max(1, n))
    except RuntimeError:  # the backend is already initialised
        pass
    return n


def cache_dir():
    """The persistent compilation cache directory: ``$JAXPLAN_CACHE_DIR``, else
    ``$XDG_CACHE_HOME/jaxplan/xla`` (``~/.cache/jaxplan/xla``)."""
    import os
    from pathlib import Path

    if os.environ.get("JAXPLAN_CACHE_DIR"):
        return Path(os.environ["JAXPLAN_CACHE_DIR"])
    base = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    return base / "jaxplan" / "xla"


def enable_compile_cache(path=None):
    """Turn on JAX's persistent compilation cache (every program, however
    quick to compile), so that a second run of the same campaign compiles
    nothing. Returns the directory, or None if it cannot be created."""
    from pathlib import Path

    import jax

    d = Path(path) if path else cache_dir()
    try:
        d.mkdir(parents=True, exist_ok=True)
    except OSError:
        return None
    jax.config.update("jax_compilation_cache_dir", str(d))
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)
    jax.config.update("jax_persistent_cache_min_entry_size_bytes", 0)
    return d


from ._util import prefer_wide_vectors_on_cpu, unroll_threefry_on_cpu  # noqa: E402

prefer_wide_vectors_on_cpu()  # before any module below can start JAX's backend
unroll_threefry_on_cpu()

from . import attitude, cw, guidance, kinematics, los, potential, riccati, scenario, target  # noqa: E402


def load(path):
    """The per-scenario table of a results file (pandas DataFrame); see ``store.load``."""
    from .store import load as _load

    return _load(path)


__all__ = [
    "attitude",
    "cache_dir",
    "enable_compile_cache",
    "use_all_cores",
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
