"""Outcome digests of reference campaigns: the bits that a refactor must not move.

``digest(path, n)`` plans rows 0..n-1 of grid point 0 of a campaign file
through the compiled campaign program (``program.run_scenarios``, as
``jaxplan sweep`` does) and returns the SHA-256 of every outcome field and
every drawn value, in name order, with its dtype and shape.

The stored values (``tests/data/outcome-digests.json``) were computed from
``main`` at commit 6dd7a49, before the planner became a package (issue 22):
smoke, envisat and smoke-fixed in that checkout, tiny with this file run
against a worktree of it (``PYTHONPATH=<worktree>:tests``), on the 2-core
x86-64 CI-class machine, float64, one CPU device. ``python -m tests.digests``
prints today's. XLA
compiles for the host's instruction set, so another processor family may
round differently; the test says so when the host differs.
"""

from __future__ import annotations

import hashlib
import sys

import numpy as np

try:
    from tiny_campaign import TINY
except ImportError:  # run as python -m tests.digests
    from tests.tiny_campaign import TINY

# name: (campaign file or mapping, scenario rows, scenario overrides)
REFERENCES = {
    # The small campaign of the sweep tests (N_S 8, N_int 4: quick to
    # compile), grid point 0: the one the default test run checks.
    "tiny": (TINY, 6, {}),
    "smoke": ("campaigns/smoke.yaml", 24, {}),
    "envisat": ("campaigns/envisat.yaml", 100, {}),
    # The station held as configured: the path whose discarded first
    # guidance pass issue 22 removes.
    "smoke-fixed": ("campaigns/smoke.yaml", 24, {"guidance": {"station_mode": "fixed"}}),
}


def _campaign(path, overrides: dict):
    from jaxplan.campaign import campaign_from_dict
    from jaxplan.config import read_yaml

    data = dict(path) if isinstance(path, dict) else read_yaml(path)
    if overrides:
        sc = dict(data.get("scenario") or {})
        for sec, kv in overrides.items():
            sc[sec] = {**(sc.get(sec) or {}), **kv}
        data = {**data, "scenario": sc}
    return campaign_from_dict(data)


def arrays(name: str) -> dict:
    """Every outcome field and drawn value of the reference ``name``."""
    from jaxplan.program import run_scenarios

    path, n, overrides = REFERENCES[name]
    out, params = run_scenarios(_campaign(path, overrides), 0, np.arange(n))
    return {**{f"outcome/{k}": v for k, v in out.items()}, **{f"params/{k}": v for k, v in params.items()}}


def digest_of(arrs: dict) -> str:
    h = hashlib.sha256()
    for k in sorted(arrs):
        a = np.ascontiguousarray(arrs[k])
        h.update(f"{k}:{a.dtype.str}:{a.shape};".encode())
        h.update(a.tobytes())
    return h.hexdigest()


def field_digests(arrs: dict) -> dict:
    return {k: digest_of({k: v}) for k, v in arrs.items()}


def assert_unchanged(name: str) -> None:
    """The reference ``name`` plans to its stored digest; else the fields that moved."""
    import json
    import platform
    from pathlib import Path

    import pytest

    if platform.machine() not in ("x86_64", "AMD64"):
        pytest.skip(f"digests were recorded on x86-64; XLA rounds for this host ({platform.machine()})")
    stored = json.loads((Path(__file__).parent / "data" / "outcome-digests.json").read_text())[name]
    a = arrays(name)
    assert sorted(a) == sorted(stored["fields"]), "the outcome's fields changed"
    moved = sorted(k for k, v in field_digests(a).items() if stored["fields"][k] != v)
    host = f"{platform.machine()} {platform.processor() or ''}".strip()
    assert not moved, f"{name}: these arrays moved: {moved} (recorded on x86-64 AMD EPYC; this host: {host})"
    assert digest_of(a) == stored["digest"]


if __name__ == "__main__":
    import jax

    jax.config.update("jax_enable_x64", True)
    for name in sys.argv[1:] or list(REFERENCES):
        print(name, digest_of(arrays(name)), flush=True)
