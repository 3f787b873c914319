"""Two known-spurious lines of XLA's C++ log, filtered out of the CLI's stderr.

Every program that jaxlib 0.9 loads from the persistent compilation cache
logs, on file descriptor 2,

- ``E… cpu_aot_loader.cc:…] Loading XLA:CPU AOT result. Target machine
  feature +prefer-no-gather is not supported on the host machine …`` (and
  the same for ``+prefer-no-scatter``): the CPU AOT loader takes LLVM's
  tuning attributes for required host features (jax-ml/jax#38445,
  openxla/xla#44565); the program runs correctly on this host;
- ``W… pjrt_executable.cc:…] Assume version compatibility. PjRt-IFRT does
  not track XLA executable versions.``: printed for every cached executable.

A warm ``jaxplan sweep campaigns/smoke.yaml`` printed eight of each, 16 KB
that read like a crash (issue 15). ``install`` routes fd 2 through a pipe
and a thread that forwards everything else unchanged, as it arrives: genuine
errors and warnings of XLA, ours and Python's all still reach the user. Only
whole lines that match ``SPURIOUS`` are dropped; nothing else of XLA's
logging is silenced. Remove this module once jax fixes the upstream issue.
"""

from __future__ import annotations

import atexit
import os
import re
import sys
import threading

__all__ = ["SPURIOUS", "is_spurious", "filter_chunks", "install"]

SPURIOUS = (
    re.compile(
        rb"^[EW]\d{4} [\d:.]+\s+\d+ cpu_aot_loader\.cc:\d+\] Loading XLA:CPU AOT result\. "
        rb"Target machine feature \+prefer-no-(gather|scatter) is not\s+supported on the host machine\."
    ),
    re.compile(
        rb"^[EW]\d{4} [\d:.]+\s+\d+ pjrt_executable\.cc:\d+\] Assume version compatibility\. "
        rb"PjRt-IFRT does not track XLA executable versions\.\s*$"
    ),
)

# A partial line is held back (until its end arrives) only while it could
# still be the start of an absl log line; anything else is forwarded at
# once, so that a progress bar's "\r…" updates appear live.
_LOG_START = re.compile(rb"^[EW](\d{0,4}|\d{4} .*)$", re.S)


def is_spurious(line: bytes) -> bool:
    return any(p.search(line) for p in SPURIOUS)


def filter_chunks(chunks):
    """Yield what should be written for an iterable of byte chunks read from
    the stream: whole lines (ending in "\\n" or "\\r"), minus the spurious
    ones, and partial lines that cannot be log lines, as soon as they come."""
    pending = b""
    for chunk in chunks:
        pending += chunk
        out = []
        while True:
            m = re.search(rb"[\r\n]", pending)
            if m is None:
                break
            line, pending = pending[: m.end()], pending[m.end() :]
            if not is_spurious(line):
                out.append(line)
        if pending and not _LOG_START.match(pending):
            out.append(pending)
            pending = b""
        if out:
            yield b"".join(out)
    if pending and not is_spurious(pending):
        yield pending


_installed = False


def install() -> None:
    """Route this process's fd 2 through the filter (once; a no-op where fd 2
    cannot be duplicated). Child processes inherit the filtered descriptor."""
    global _installed
    if _installed:
        return
    try:
        real = os.dup(2)
        r, w = os.pipe()
        os.dup2(w, 2)
        os.close(w)
    except OSError:
        return
    _installed = True

    def chunks():
        while True:
            try:
                b = os.read(r, 65536)
            except OSError:
                return
            if not b:
                return
            yield b

    def pump():
        for data in filter_chunks(chunks()):
            view = memoryview(data)
            while view:  # os.write may write less than asked (a signal, a slow terminal)
                try:
                    view = view[os.write(real, view) :]
                except InterruptedError:
                    continue
                except OSError:
                    break

    t = threading.Thread(target=pump, name="jaxplan-stderr-filter", daemon=True)
    t.start()

    def restore():
        try:
            sys.stderr.flush()
        except Exception:  # noqa: BLE001  (a closed stream at exit)
            pass
        os.dup2(real, 2)  # closes our write end of the pipe: the pump reads EOF
        t.join(timeout=2.0)

    atexit.register(restore)
