"""The persistent compilation cache: a second run of the same campaign, in a
new process, compiles nothing new (no new cache entries) and reuses the traced
program, with the same bits as a run without the cache."""

import hashlib
import os
import subprocess
import sys
import zlib

import pytest
import yaml
from files import assert_same_file

from jaxplan.store import read

# Cold compilations in subprocesses, by design (about 4 min): run by CI with -m slow.
pytestmark = pytest.mark.slow

CAMPAIGN = {
    "seed": 3,
    "scenarios": 4,
    "batch": 4,
    "scenario": {"planner": {"n_samples": 8, "n_int": 4}},
    "dispersions": {"target.q0": {"dist": "rotation"}},
}


def _entries(d):
    return sorted(p.name for p in d.rglob("*") if p.is_file())


def _sweeper(tmp_path, cache):
    """``run(out, *extra)``: ``jaxplan sweep`` of CAMPAIGN in a new process
    with the compilation cache ``cache``, writing ``tmp_path / out``."""
    camp = tmp_path / "c.yaml"
    camp.write_text(yaml.safe_dump(CAMPAIGN))
    env = {k: v for k, v in os.environ.items() if k != "JAXPLAN_NO_CACHE"}
    env["JAXPLAN_CACHE_DIR"] = str(cache)

    def run(out, *extra):
        r = subprocess.run(
            [sys.executable, "-m", "jaxplan", "sweep", str(camp), "-o", str(tmp_path / out), *extra],
            capture_output=True,
            text=True,
            env=env,
            timeout=600,
        )
        assert r.returncode == 0, r.stderr
        return r

    return run, env


def test_second_run_compiles_nothing_new(tmp_path):
    cache = tmp_path / "cache"
    run, env = _sweeper(tmp_path, cache)
    run("a.h5")
    first = _entries(cache)
    assert first, "the first run wrote no cache entry"
    # The traced program and its executable are kept too (the second run
    # neither traces, lowers nor compiles).
    assert any(n.endswith(".jaxexport") for n in first), first
    assert any(n.endswith(".jaxexe") for n in first), first
    (exe,) = (cache / "jaxplan-programs").glob("*.jaxexe")
    stamp = exe.stat()
    warm = run("b.h5")
    assert _entries(cache) == first, "the second run compiled something new"
    # It loaded the executable, and so did not write it again (a rewrite is
    # a new file, os.replace'd in).
    assert (exe.stat().st_ino, exe.stat().st_mtime_ns) == (stamp.st_ino, stamp.st_mtime_ns)
    # Loading cached programs makes XLA log two known-spurious lines per
    # program (jaxplan/_stderr.py, issue 15); the CLI filters them out.
    for spurious in ("cpu_aot_loader", "Assume version compatibility"):
        assert spurious not in warm.stderr, warm.stderr
    assert_same_file(tmp_path / "a.h5", tmp_path / "b.h5")
    # --no-cache leaves the directory alone.
    other = tmp_path / "cache2"
    env["JAXPLAN_CACHE_DIR"] = str(other)
    run("c.h5", "--no-cache")
    assert not other.exists() or not _entries(other)
    # The deserialised program computes the same bits as a freshly traced one.
    assert_same_file(tmp_path / "b.h5", tmp_path / "c.h5")


def test_a_damaged_executable_is_ignored_and_removed(tmp_path):
    """A program executable in the cache that was cut short or altered on
    disk is not handed to XLA: the run falls back on the traced program,
    whose compilation JAX's persistent cache serves, computes the same
    bits, and removes the damaged file. It does not save that executable:
    jaxlib 0.9 serialises one loaded from its cache without its machine
    code (``test_an_executable_from_xlas_cache_is_never_saved``)."""
    cache = tmp_path / "cache"
    run, _ = _sweeper(tmp_path, cache)
    run("a.h5")
    (exe,) = (cache / "jaxplan-programs").glob("*.jaxexe")
    good = exe.read_bytes()
    assert _intact(good)
    head = len(MAGIC) + 32
    # The executable itself altered, its container whole: zlib and pickle
    # would take it, only the digest tells.
    blob = bytearray(zlib.decompress(good[head:]))
    blob[len(blob) // 2] ^= 0xFF
    inner = good[:head] + zlib.compress(bytes(blob), 1)
    damaged = (
        ("cut.h5", good[: len(good) // 2]),
        ("flip.h5", _flip(good, len(good) // 2)),
        ("header.h5", _flip(good, 3)),
        ("inner.h5", inner),
    )
    for name, bad in damaged:
        assert not _intact(bad), name
        exe.write_bytes(bad)
        run(name)
        assert_same_file(tmp_path / "a.h5", tmp_path / name)
        assert not exe.exists(), f"{name}: the damaged executable was left in the cache"
    run("after.h5")  # no executable now: the traced program and XLA's cache
    assert_same_file(tmp_path / "a.h5", tmp_path / "after.h5")


def test_an_executable_from_xlas_cache_is_never_saved(tmp_path):
    """The program's executable missing while JAX's persistent cache holds
    its compilation (a jaxplan upgrade that leaves the program as it was,
    the ``jaxplan-programs`` directory cleared): the run compiles from that
    cache and saves no executable, and every later run, which would have
    loaded a saved one and failed at its first call (jaxlib 0.9 serialises
    a cache-loaded executable without its machine code: "Function ... not
    found"), computes the same bits."""
    cache = tmp_path / "cache"
    run, _ = _sweeper(tmp_path, cache)
    run("a.h5")
    progs = cache / "jaxplan-programs"
    for f in progs.glob("*.jaxexe"):
        f.unlink()
    for name in ("b.h5", "c.h5", "d.h5"):
        run(name)
        assert not list(progs.glob("*.jaxexe")), f"{name}: an executable loaded from XLA's cache was saved"
        assert_same_file(tmp_path / "a.h5", tmp_path / name)


MAGIC = b"jaxplan-exe-1\n"  # the executable file's first line (jaxplan/program.py)


def _intact(b: bytes) -> bool:
    """The executable file's header: the magic line, then the sha256 of the rest."""
    n = len(MAGIC)
    return b.startswith(MAGIC) and hashlib.sha256(b[n + 32 :]).digest() == b[n : n + 32]


def _flip(b: bytes, i: int) -> bytes:
    return b[:i] + bytes([b[i] ^ 0xFF]) + b[i + 1 :]


def test_rows_do_not_depend_on_the_device_count(tmp_path):
    """`jaxplan sweep` shards each call over one CPU device per core, with
    `batch` scenarios per device: the rows are bit-identical to one device."""
    camp = tmp_path / "c.yaml"
    camp.write_text(yaml.safe_dump(CAMPAIGN | {"scenarios": 6, "batch": 2}))
    rows = []
    for n in ("1", "2"):
        env = dict(os.environ, JAXPLAN_NO_CACHE="1", JAXPLAN_DEVICES=n)
        out = tmp_path / f"d{n}.h5"
        r = subprocess.run(
            [sys.executable, "-m", "jaxplan", "sweep", str(camp), "-o", str(out)],
            capture_output=True,
            text=True,
            env=env,
            timeout=600,
        )
        assert r.returncode == 0, r.stderr
        assert (f"x {n} devices" in r.stderr) == (n == "2"), r.stderr
        rows.append({k: v.tobytes() for k, v in read(out).items() if not k.endswith("wall_s")})
    assert rows[0].keys() == rows[1].keys()
    assert any(k.startswith("trajectories/") for k in rows[0])
    for k in rows[0]:
        assert rows[0][k] == rows[1][k], k
