"""SIGKILL at random moments of a real ``jaxplan sweep`` subprocess, some aimed
inside the write window, then ``--resume``: every resumed file is
bit-identical to the uninterrupted run (``/trajectories`` included, ``wall``
columns aside), and no resume fails.

The kills come in three kinds, in turn: (a) while the DIRTY marker is up
(the store is writing the HDF5 file; ``JAXPLAN_TEST_WRITE_PAUSE`` stretches
that window so a kill can be put inside it), (b) a random time after a
random chunk's progress line, (c) a uniformly random time over the whole run
(start-up and compilation included). Every fourth resume is killed too
before the last one finishes the file. A kill "landed inside a write" when
the marker is still there after the process is gone.
"""

import subprocess
import time

import numpy as np
import pytest
import yaml
from files import assert_same_file
from sweep_process import sweep_cmd as _cmd
from sweep_process import sweep_env as _env
from tiny_campaign import TINY

pytestmark = pytest.mark.slow  # about 60 warm subprocess runs and one cold (8-10 min)

N_KILLS = 54
CAMPAIGN = {**TINY, "scenarios": 16}  # 2 grid points x 16: 8 chunks of 4


def _kill(proc, out, kind, rng, t_run):
    """SIGKILL proc at a moment of the given kind; True if inside a write."""
    dirty = out.with_name(out.name + ".journal") / "DIRTY"
    t0 = time.monotonic()
    if kind == "write":
        while not dirty.exists() and proc.poll() is None and time.monotonic() - t0 < 120:
            time.sleep(0.001)
        time.sleep(rng.uniform(0, 0.25))
    elif kind == "chunk":
        k = int(rng.integers(1, 8))
        for line in proc.stderr:
            if line.startswith(f"chunk {k}/") or time.monotonic() - t0 > 120:
                break
        time.sleep(rng.uniform(0, 0.08))
    else:
        time.sleep(rng.uniform(0, t_run))
    proc.kill()
    proc.wait(timeout=60)
    return dirty.exists()


def test_sigkill_at_random_moments_then_resume_is_bit_identical(tmp_path):
    cache = tmp_path / "cache"
    camp_file = tmp_path / "c.yaml"
    camp_file.write_text(yaml.safe_dump(CAMPAIGN))
    ref = tmp_path / "ref.h5"
    r = subprocess.run(_cmd(camp_file, ref), env=_env(cache), capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    t = time.monotonic()  # a warm run: what the random moments of kind (c) span
    warm = _cmd(camp_file, tmp_path / "warm.h5")
    r = subprocess.run(warm, env=_env(cache), capture_output=True, timeout=600)
    t_run = time.monotonic() - t
    assert r.returncode == 0

    rng = np.random.default_rng(15)
    kinds = ("write", "chunk", "any")
    inside, repaired, nested = 0, 0, 0
    for i in range(N_KILLS):
        kind = kinds[i % 3]
        out = tmp_path / f"k{i}" / "out.h5"
        out.parent.mkdir()
        proc = subprocess.Popen(
            _cmd(camp_file, out),
            env=_env(cache, pause=0.01 if kind == "write" else None),
            stderr=subprocess.PIPE,
            stdout=subprocess.DEVNULL,
            text=True,
        )
        inside += _kill(proc, out, kind, rng, t_run)
        proc.stderr.close()
        if i % 4 == 3 and out.exists():  # kill the resume too
            proc = subprocess.Popen(
                _cmd(camp_file, out, "--resume"),
                env=_env(cache, pause=0.01),
                stderr=subprocess.PIPE,
                stdout=subprocess.DEVNULL,
                text=True,
            )
            inside += _kill(proc, out, "write", rng, t_run)
            proc.stderr.close()
            nested += 1
        # The file may not exist yet (killed before it was created): then the user runs it again.
        extra = ("--resume",) if out.exists() else ()
        r = subprocess.run(_cmd(camp_file, out, *extra), env=_env(cache), capture_output=True, text=True)
        assert r.returncode == 0 and "Traceback" not in r.stderr, (i, kind, r.stderr)
        repaired += "repaired" in r.stderr
        assert_same_file(ref, out)
        assert not out.with_name(out.name + ".journal").exists()
    print(f"\n{N_KILLS + nested} kills ({nested} of a resume), {inside} inside a write, {repaired} rebuilt")
    assert inside >= N_KILLS // 4  # the aim worked: many kills landed inside a write
