"""One writer per results file (issue 22), with real ``jaxplan sweep``
processes: a second sweep on a file that another process is writing is
refused in one line with exit 2 and leaves the writer alone, which finishes
the same file as an uninterrupted run; a lock left by a SIGKILLed writer
does not block ``--resume``."""

import os
import socket
import subprocess
import sys
import threading

import pytest
import yaml
from files import assert_same_file
from sweep_process import sweep_cmd as _cmd
from sweep_process import sweep_env as _env
from tiny_campaign import TINY

from jaxplan import store

CAMPAIGN = {**TINY, "scenarios": 8}  # 2 grid points x 8: 4 chunks of 4


def _wait_for_chunk(proc, k=1, timeout=300):
    """Read the writer's stderr up to its k-th chunk line; a writer silent
    for ``timeout`` s is killed (a watchdog, so that the read ends)."""
    dog = threading.Timer(timeout, proc.kill)
    dog.start()
    try:
        for line in proc.stderr:
            if line.startswith(f"chunk {k}/"):
                return
    finally:
        dog.cancel()
    raise AssertionError(f"the writer ended before chunk {k} (exit {proc.wait()})")


@pytest.fixture(scope="module")
def setup(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("writers")
    cache = tmp / "cache"
    camp_file = tmp / "c.yaml"
    camp_file.write_text(yaml.safe_dump(CAMPAIGN))
    ref = tmp / "ref.h5"  # the uninterrupted run (also warms the cache)
    r = subprocess.run(_cmd(camp_file, ref), env=_env(cache), capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    return tmp, cache, camp_file, ref


@pytest.mark.slow  # real sweeps in subprocesses, one of them compiling cold
def test_a_second_writer_is_refused_and_the_first_finishes_the_same_file(setup):
    tmp, cache, camp_file, ref = setup
    out = tmp / "two.h5"
    # The writes are stretched (0.2 s between datasets) so that the first
    # writer is still writing when the others try.
    first = subprocess.Popen(
        _cmd(camp_file, out), env=_env(cache, pause=0.2), stderr=subprocess.PIPE, text=True
    )
    try:
        _wait_for_chunk(first, 1)
        for extra in (("--resume",), ("--force",), ()):
            r = subprocess.run(
                _cmd(camp_file, out, *extra), env=_env(cache), capture_output=True, text=True, timeout=300
            )
            lines = r.stderr.strip().splitlines()
            assert r.returncode == 2, (extra, r.stderr)
            # Our start-up line, then the refusal: one line, no traceback.
            assert len(lines) == 2 and "Traceback" not in r.stderr, (extra, r.stderr)
            assert lines[1] == (
                f"jaxplan: error: {out} is being written by process {first.pid} on host "
                f"{socket.gethostname()} (since {lines[1].split('(since ')[1].split(')')[0]}); "
                f"wait for it to finish, or stop it (then finish the file with --resume)"
            ), lines[1]
            assert first.poll() is None, "the running writer was disturbed"
        rest = first.stderr.read()
        assert first.wait(timeout=600) == 0, rest
    finally:
        if first.poll() is None:
            first.kill()
    assert "chunk 4/4" in rest
    assert_same_file(ref, out)
    assert not out.with_name(out.name + ".journal").exists()
    assert not out.with_name(out.name + ".lock").exists()  # a writer that is done leaves no lock


@pytest.mark.slow
def test_a_lock_left_by_a_sigkilled_writer_does_not_block_resume(setup):
    tmp, cache, camp_file, ref = setup
    out = tmp / "killed.h5"
    proc = subprocess.Popen(
        _cmd(camp_file, out), env=_env(cache, pause=0.05), stderr=subprocess.PIPE, text=True
    )
    _wait_for_chunk(proc, 2)
    proc.kill()
    proc.wait(timeout=60)
    proc.stderr.close()
    lock = out.with_name(out.name + ".lock")
    assert lock.exists() and f"pid: {proc.pid}" in lock.read_text()  # the dead writer's name is still there
    r = subprocess.run(_cmd(camp_file, out, "--resume"), env=_env(cache), capture_output=True, text=True)
    assert r.returncode == 0 and "Traceback" not in r.stderr, r.stderr
    assert_same_file(ref, out)
    assert not lock.exists()


def test_the_lock_is_the_open_descriptor_not_the_file(tmp_path):
    """In-process: held, a second taker is refused with the holder's name;
    released (or with only a stale file left), it can be taken again."""
    path = tmp_path / "r.h5"
    with store.writer_lock(path):
        text = path.with_name("r.h5.lock").read_text()
        assert yaml.safe_load(text)["pid"] == os.getpid()
        # Reading the file above (another descriptor, opened and closed)
        # must not have dropped the lock: a child process is refused.
        code = (
            "import sys; from jaxplan import store\n"
            "try:\n"
            f"    with store.writer_lock({str(path)!r}): sys.exit(0)\n"
            "except store.ResultsError as e:\n"
            "    print(e); sys.exit(3)\n"
        )
        r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
        assert r.returncode == 3, r.stderr
        assert f"being written by process {os.getpid()} on host {socket.gethostname()}" in r.stdout
    assert not path.with_name("r.h5.lock").exists()
    path.with_name("r.h5.lock").write_text("pid: 1\nhost: elsewhere\nsince: then\n")  # stale: nobody holds it
    with store.writer_lock(path):
        assert yaml.safe_load(path.with_name("r.h5.lock").read_text())["pid"] == os.getpid()


def test_a_file_system_that_cannot_lock_is_one_message(tmp_path, monkeypatch):
    """Only a lock held by another writer reads 'being written'; a file
    system without locks (ENOLCK) gets its own message, and no traceback."""
    import errno
    import fcntl

    def no_locks(fd, op):
        raise OSError(errno.ENOLCK, os.strerror(errno.ENOLCK))

    monkeypatch.setattr(fcntl, "flock", no_locks)
    with pytest.raises(store.ResultsError) as e:
        with store.writer_lock(tmp_path / "r.h5"):
            pass
    assert "cannot take the writer lock" in str(e.value) and "being written" not in str(e.value)
