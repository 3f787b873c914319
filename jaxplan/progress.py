"""The progress display of ``jaxplan sweep``: a bar on a terminal, one line
per chunk otherwise, with the rate, the ETA and the running success rate.

The rate and the ETA leave out compilation: the first chunk of a cold run
spends most of its time compiling the planner (a minute or more) and would
otherwise promise an ETA many times the truth. Each chunk reports the
seconds its process spent compiling (``program.compile_seconds``); the rate
is the scenarios done over the elapsed time less that. Compilation in one
process (the local executor) is serial, so the seconds add up; Dask workers
compile side by side, so the longest one counts. Before the first chunk the
display says that it is compiling or loading the program.
"""

from __future__ import annotations

import math
import sys
import time

__all__ = ["Progress"]


def _eta(s: float) -> str:
    """Seconds as ``12.3 s`` under a minute, ``HH:MM:SS`` above, ``--:--:--``
    when unknown."""
    if not math.isfinite(s):
        return "--:--:--"
    return f"{s:.1f} s" if s < 60 else time.strftime("%H:%M:%S", time.gmtime(s))


class Progress:
    def __init__(self, total: int, done: int, stream=None, parallel_compile: bool = False):
        self.stream = stream or sys.stderr
        self.tty = self.stream.isatty()
        self.total, self.done0, self.done = total, done, done
        self.succ = 0
        self.n = 0
        self.compile = 0.0
        self.parallel = parallel_compile
        self.t0 = time.perf_counter()

    def start(self, chunks: int | None) -> None:
        """The line before the first chunk: what is about to happen (``chunks``
        None: a stopping rule decides how many)."""
        what = f"in {chunks} chunk(s)" if chunks is not None else "at most, until the stopping rule is met"
        msg = f"{self.total - self.done}/{self.total} scenarios to run {what}; "
        msg += "compiling or loading the planner program"
        if self.tty:
            self.stream.write(f"\r{msg}…".ljust(100))
        else:
            self.stream.write(f"{msg}\n")
        self.stream.flush()

    def update(self, n: int, n_succ: int, label: str, compile_s: float = 0.0):
        self.done += n
        self.n += n
        self.succ += n_succ
        self.compile = max(self.compile, compile_s) if self.parallel else self.compile + compile_s
        dt = time.perf_counter() - self.t0 - self.compile
        rate = self.n / dt if dt > 0 else float("nan")
        eta = (self.total - self.done) / rate if rate > 0 else float("nan")
        sr = 100.0 * self.succ / max(self.n, 1)
        eta_s = _eta(eta)
        if self.tty:
            w = 30
            fill = int(w * self.done / max(self.total, 1))
            msg = (
                f"\r[{'#' * fill}{'.' * (w - fill)}] {self.done}/{self.total} "
                f"{rate:6.1f} scen/s  ETA {eta_s}  success {sr:5.1f}%  {label}"
            )
            self.stream.write(msg[:160].ljust(100))
        else:
            self.stream.write(
                f"chunk {label}: {self.done}/{self.total} done, {rate:.1f} scenarios/s, "
                f"ETA {eta_s}, success {sr:.1f}% this run\n"
            )
        self.stream.flush()

    def close(self):
        if self.tty:
            self.stream.write("\n")
            self.stream.flush()
