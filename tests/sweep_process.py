"""A real ``jaxplan sweep`` in a subprocess, as the kill and writer tests run it."""

import os
import sys


def sweep_env(cache, pause=None):
    """The environment of a sweep subprocess: its own compilation cache
    (warm after the first run), unbuffered stderr, and optionally
    ``JAXPLAN_TEST_WRITE_PAUSE`` seconds between the datasets of a write."""
    env = {k: v for k, v in os.environ.items() if k not in ("JAXPLAN_NO_CACHE", "JAXPLAN_TEST_WRITE_PAUSE")}
    env.update(JAXPLAN_CACHE_DIR=str(cache), PYTHONUNBUFFERED="1")
    if pause:
        env["JAXPLAN_TEST_WRITE_PAUSE"] = str(pause)
    return env


def sweep_cmd(camp_file, out, *extra):
    """``jaxplan sweep CAMP -o OUT --chunk 4 [extra]`` as an argument list."""
    return [sys.executable, "-m", "jaxplan", "sweep", str(camp_file), "-o", str(out), "--chunk", "4", *extra]
