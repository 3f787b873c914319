"""Outcome digests of reference campaigns: the bits that a refactor must not move.

``digest(path, n)`` plans rows 0..n-1 of grid point 0 of a campaign file
through the compiled campaign program (``program.run_scenarios``, as
``jaxplan sweep`` does) and returns the SHA-256 of every outcome field and
every drawn value, in name order, with its dtype and shape.

XLA compiles for the host's instruction set, so the digests are kept per
host family (``host_key``: machine, CPU vendor, AVX-512) in
``tests/data/outcome-digests.json``. Until 8f60df2 they were those of
5033a58 (issue 22's last), recorded on three host families; 8f60df2 formed
the IK's small matrix products as broadcast multiply-adds (issue 24), and
e9753bf (whose planner 2f35a1b's is, with a docstring changed) gives the
campaign program one LQR gain table per batch over
ln(α/β') instead of one over ln d per scenario and pass (issue 24). Each
moved the last bits; each was paired against the code before it on
campaigns of 1,000-2,000 scenarios (docs/scaling.md); 3bd3c64 then moved
min_manipulability alone, and 3cdbaaa (the approach's padding steps
skipped by a branch) moved the waypoints in their last bits, its success
and failure bits the same on 7,000 paired rows (docs/scaling.md). 5877e6c
lets XLA's CPU code use 512-bit vectors on an AVX-512 host
(``_util.prefer_wide_vectors_on_cpu``), which moved the last bits there
(8,999 of 9,000 paired rows classified the same, docs/scaling.md) and
nowhere else. The references are 5877e6c's (``REFERENCE_COMMIT`` below):

- ``x86_64 AuthenticAMD avx512``: computed on a 2-core AMD EPYC of CPU
  family 26 with AVX-512 (``python -m tests.digests --record`` with
  ``jaxplan/`` at the reference, 2026-12-24);
- other families, the EPYC without AVX-512 of the earlier records
  included, have no record: there the reference is computed from git, as
  below, until one is recorded.

On a host family with no record, the reference is computed on the spot
from ``REFERENCE_COMMIT``'s code (``git archive``; a subprocess), so the
comparison is always with the code before the change, on the same host.
Float64, one CPU device. ``python -m tests.digests`` prints today's;
``--record`` writes them as this host family's record, and refuses unless
``jaxplan/`` is REFERENCE_COMMIT's (a record of other code is no reference).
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


# The commit whose outputs the digests are: 5877e6c (512-bit vectors on an
# AVX-512 host; elsewhere its bits are 3cdbaaa's). Before it 3cdbaaa (issue
# 24's skipped padding steps: the waypoints moved in their last bits), 3bd3c64
# (issue 24's division-free determinant), 2f35a1b (the shared gain table,
# e9753bf, and a docstring), 8f60df2 (the IK products), and 5033a58
# (issue 22's last), checked bit-identical to 6dd7a49 on the host of the
# first record.
REFERENCE_COMMIT = "5877e6c"


def host_key() -> str:
    """The host family XLA compiles for: machine, CPU vendor, AVX-512 or not
    (the vector width changes the order of floating-point reductions), and
    a vector width set in ``XLA_FLAGS`` other than jaxplan's own."""
    import platform
    from pathlib import Path

    vendor, flags = "", ""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("vendor_id") and not vendor:
                vendor = line.split(":", 1)[1].strip()
            if line.startswith("flags") and not flags:
                flags = line.split(":", 1)[1]
    except OSError:
        pass
    wide = "avx512" if "avx512f" in flags.split() else ""
    # A vector width in XLA_FLAGS other than the one jaxplan sets on this
    # host (_util.prefer_wide_vectors_on_cpu: 512 with AVX-512) is a family
    # of its own: no record, so its reference is computed from git.
    import os

    widths = [w.split("=")[-1] for w in os.environ.get("XLA_FLAGS", "").split() if "prefer_vector_width" in w]
    own = f"vw{widths[-1]}" if widths and widths[-1] != ("512" if wide else None) else ""
    return " ".join(x for x in (platform.machine(), vendor, wide, own) if x)


def _stored(name: str):
    """The recorded digests of ``name`` for this host family, or None."""
    import json
    from pathlib import Path

    hosts = json.loads((Path(__file__).parent / "data" / "outcome-digests.json").read_text())
    rec = hosts.get(host_key())
    return None if rec is None else rec.get(name)


def _from_git(name: str):
    """The digests of ``name`` computed by REFERENCE_COMMIT's code on this
    host (``git archive`` into a temporary directory, planned in a
    subprocess), or None where there is no git history."""
    import json
    import os
    import subprocess
    import tempfile
    from pathlib import Path

    root = Path(__file__).resolve().parent.parent
    with tempfile.TemporaryDirectory() as d:
        try:
            tar = subprocess.run(
                ["git", "-C", str(root), "archive", REFERENCE_COMMIT], capture_output=True, check=True
            ).stdout
        except (OSError, subprocess.CalledProcessError):
            return None
        subprocess.run(["tar", "-x", "-C", d], input=tar, check=True)
        env = {**os.environ, "PYTHONPATH": f"{d}:{d}/tests"}
        code = (
            "import json, jax; jax.config.update('jax_enable_x64', True)\n"
            "from digests import arrays, digest_of, field_digests\n"
            f"a = arrays({name!r})\n"
            "print(json.dumps({'digest': digest_of(a), 'fields': field_digests(a)}))"
        )
        out = subprocess.run(
            [sys.executable, "-c", code], env=env, cwd=d, capture_output=True, text=True, check=True
        )
        return json.loads(out.stdout.strip().splitlines()[-1])


# Outcome fields added since REFERENCE_COMMIT, and the value that the
# reference campaigns (without ``planner.dynamics_checks``, without
# ``arm.qddd_max``, free-flying) must give them on every row: issue 23's
# dynamics peaks and base drift (NaN: not computed) and jerk window (0: no
# jerk limit). Every other field
# must be bit-identical.
NEW_FIELDS = {
    "outcome/peak_tau_frac": np.nan,
    "outcome/peak_base_force_frac": np.nan,
    "outcome/peak_base_torque_frac": np.nan,
    "outcome/jerk_window": 0.0,
    "outcome/peak_base_drift_deg": np.nan,
}


# Scenario keys added since REFERENCE_COMMIT (issue 23): at their defaults
# they change no result, but every config hash (a results file without the
# new outcome columns cannot be resumed into).
NEW_KEYS = (
    "arm.link_mass",
    "arm.link_com",
    "arm.link_inertia",
    "arm.tau_max",
    "arm.qddd_max",
    "chaser.mode",
    "chaser.inertia",
    "chaser.torque_max",
    "planner.dynamics_checks",
)


def hash_without_new_keys(camp) -> str:
    """``camp.config_hash()`` computed without ``NEW_KEYS``: what it was
    before they existed (the same recipe as ``Campaign.config_hash``)."""
    import hashlib
    import json

    r = camp.resolved()
    r.pop("output")
    r.pop("name")
    r["scenario"]["arm"].pop("preset", None)
    for key in NEW_KEYS:
        sec, name = key.split(".")
        r["scenario"][sec].pop(name)
    if r["scenario"]["planner"].get("cloud_precision") == "float64":  # as Campaign.config_hash
        r["scenario"]["planner"].pop("cloud_precision")
    return hashlib.sha256(json.dumps(r, sort_keys=True).encode()).hexdigest()


def assert_unchanged(name: str) -> None:
    """The reference ``name`` plans to its digest of REFERENCE_COMMIT on this
    host family (recorded in ``tests/data/outcome-digests.json``, or else
    computed from git on this host); else the fields that moved."""
    import pytest

    stored = _stored(name) or _from_git(name)
    if stored is None:
        pytest.skip(f"no digests recorded for this host ({host_key()}) and no git history to compute them")
    a = arrays(name)
    new = sorted(set(a) - set(stored["fields"]))
    # Fields the reference lacks are NEW_FIELDS only (a reference computed
    # after they came has them, and compares them as any other).
    assert new == sorted(set(NEW_FIELDS) - set(stored["fields"])), f"the outcome's fields changed: new {new}"
    assert set(stored["fields"]) <= set(a), "outcome fields were lost"
    for k, want in NEW_FIELDS.items():
        got = a.pop(k) if k in new else a[k]
        same = np.isnan(got) if np.isnan(want) else got == want
        assert np.all(same), f"{k} is not {want} without the checks or the limit that set it"
    moved = sorted(k for k, v in field_digests(a).items() if stored["fields"][k] != v)
    assert not moved, f"{name}: these arrays moved: {moved} (host {host_key()})"
    assert digest_of(a) == stored["digest"]


if __name__ == "__main__":
    import json
    from pathlib import Path

    import jax

    jax.config.update("jax_enable_x64", True)
    record = "--record" in sys.argv
    if record:  # a reference is REFERENCE_COMMIT's planner, nothing else
        import subprocess

        root = Path(__file__).resolve().parent.parent
        same = subprocess.run(["git", "-C", str(root), "diff", "--quiet", REFERENCE_COMMIT, "--", "jaxplan"])
        if same.returncode != 0:
            sys.exit(f"jaxplan/ differs from REFERENCE_COMMIT {REFERENCE_COMMIT}: nothing recorded")
    names = [a for a in sys.argv[1:] if a != "--record"] or list(REFERENCES)
    rec = {}
    for name in names:
        a = arrays(name)
        rec[name] = {"digest": digest_of(a), "fields": field_digests(a)}
        print(name, rec[name]["digest"], flush=True)
    if record:
        f = Path(__file__).parent / "data" / "outcome-digests.json"
        hosts = json.loads(f.read_text())
        hosts[host_key()] = {**hosts.get(host_key(), {}), **rec}
        f.write_text(json.dumps(hosts, indent=1, sort_keys=True) + "\n")
        print(f"recorded for {host_key()} in {f}")
