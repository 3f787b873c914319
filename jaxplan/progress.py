"""The progress display of ``jaxplan sweep``: a bar on a terminal, one line
per chunk otherwise, with the rate, the ETA and the running success rate.

The rate and the ETA leave out compilation: the first chunk of a cold run
spends most of its time compiling the planner (a minute or more) and would
otherwise promise an ETA many times the truth. Each chunk reports the
seconds its process spent compiling (``program.compile_seconds``); the rate
is the scenarios done over the elapsed time less that. Compilation in one
process (the local executor) is serial, so the seconds add up; Dask workers
compile side by side, so the longest one counts. Before the first chunk the
display says that it is compiling or loading the program, and how long it
has been at it: the seconds count up in place on a terminal, and a line is
added every ``TICK_S`` seconds otherwise (a cold compilation is the longest
silence a new user meets, issue 24).
"""

from __future__ import annotations

import math
import sys
import threading
import time

__all__ = ["Progress"]

TICK_S = 10.0  # seconds between the lines that say the compilation is still going (not on a terminal)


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
        self._lock = threading.Lock()
        self._first = threading.Event()  # set by the first chunk (or close)
        self._ticker = None

    def start(self, chunks: int | None) -> None:
        """The line before the first chunk: what is about to happen (``chunks``
        None: a stopping rule decides how many)."""
        what = f"in {chunks} chunk(s)" if chunks is not None else "at most, until the stopping rule is met"
        msg = f"{self.total - self.done}/{self.total} scenarios to run {what}; "
        msg += "compiling or loading the planner program"
        with self._lock:
            if self.tty:
                self.stream.write(f"\r{msg}…".ljust(100))
            else:
                self.stream.write(f"{msg}\n")
            self.stream.flush()
        self._ticker = threading.Thread(target=self._tick, args=(msg,), daemon=True)
        self._ticker.start()

    def _tick(self, msg: str) -> None:
        """Until the first chunk: the elapsed seconds, in place on a terminal
        (each second), as a line every ``TICK_S`` seconds otherwise."""
        every = 1.0 if self.tty else TICK_S
        while not self._first.wait(every):
            el = time.perf_counter() - self.t0
            with self._lock:
                if self._first.is_set():
                    return
                if self.tty:
                    self.stream.write(f"\r{msg}… {el:.0f} s".ljust(100))
                else:
                    self.stream.write(f"still compiling or loading the planner program: {el:.0f} s elapsed\n")
                self.stream.flush()

    def stop(self) -> None:
        """Stop the compiling ticker (idempotent)."""
        self._first.set()
        if self._ticker is not None:
            self._ticker.join()
            self._ticker = None

    def update(self, n: int, n_succ: int, label: str, compile_s: float = 0.0):
        self.stop()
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
        self.stop()
        if self.tty:
            self.stream.write("\n")
            self.stream.flush()
