"""``jaxplan sweep``: the driver that runs a campaign, chunk by chunk, into one
results file.

The layers, bottom up: the models and ``planner``; ``scenario`` and
``campaign`` (the inputs); ``program`` (the compiled, batched planner:
``run_scenarios``); ``executors`` (where chunks are computed: in this process
or on Dask); ``store`` (the HDF5 file and its journal); ``report`` and the
CLI on top. This module only joins them: it decides which chunks are left
(``stopping.Plan``: all of them, or block by block under a stopping rule),
hands them to an executor, passes each finished one to the store, shows
progress, and stops cleanly on SIGINT/SIGTERM (after the chunk in flight is
written; ``--resume`` runs the chunks not yet done). What survives a harder
stop (SIGKILL, a power loss) is the store's guarantee, in ``jaxplan.store``.
"""

from __future__ import annotations

import signal
import sys
from pathlib import Path

import numpy as np

from . import executors, store
from .campaign import Campaign
from .executors import ExecutorError
from .program import _devices, run_scenarios
from .progress import Progress
from .stopping import Plan
from .store import (
    METRICS,
    TRAJECTORY,
    ResultsError,
    grid_scenario,
    load,
    open_results,
    scenario_of_row,
    summarise,
    wilson,
)

__all__ = [
    "METRICS",
    "TRAJECTORY",
    "ResultsError",
    "SweepInterrupted",
    "run_scenarios",
    "run_sweep",
    "wilson",
    "summarise",
    "open_results",
    "load",
    "scenario_of_row",
    "grid_scenario",
]


class SweepInterrupted(Exception):
    """SIGINT/SIGTERM: the run stopped after writing the chunks in flight."""


class _Stop:
    """SIGINT/SIGTERM handler: stop after the chunk in flight is written."""

    def __init__(self):
        self.requested = False
        self.old = {}

    def __enter__(self):
        def handler(signum, frame):
            if self.requested:  # a second signal: leave now (the journal keeps what was finished)
                raise KeyboardInterrupt
            self.requested = True

        for s in (signal.SIGINT, signal.SIGTERM):
            try:
                self.old[s] = signal.signal(s, handler)
            except ValueError:  # not the main thread
                pass
        return self

    def __exit__(self, *exc):
        for s, h in self.old.items():
            signal.signal(s, h)
        return False


def run_sweep(
    camp: Campaign,
    out: str | Path | None = None,
    chunk: int | None = None,
    resume: bool = False,
    force: bool = False,
    stream=None,
    executor: str = "local",
    scheduler: str | None = None,
    n_workers: int | None = None,
) -> Path:
    """Run (or finish, with ``resume``) a campaign into its results file.

    Raises ``ResultsError`` for a file that exists (without ``force`` or
    ``resume``), is missing or damaged beyond repair (``resume``) or belongs
    to another configuration, or an executor that cannot run, and
    ``SweepInterrupted`` after SIGINT/SIGTERM (the file then holds every
    chunk finished so far).
    """
    path = Path(out or camp.output)
    if executor not in ("local", "dask"):
        raise ValueError(f"executor must be 'local' or 'dask', not {executor!r}")
    chunk = int(chunk or camp.batch * (_devices() if executor == "local" else 1))
    if chunk < 1:
        raise ValueError("chunk must be >= 1")
    # One writer per file, for the whole run (``store.writer_lock``): a second
    # sweep on the same file is refused before it reads or writes anything.
    with store.writer_lock(path):
        plan = _open(camp, path, chunk, resume, force, stream)
        return _run(camp, path, plan, stream, executor, scheduler, n_workers)


def _open(camp: Campaign, path: Path, chunk: int, resume: bool, force: bool, stream) -> Plan:
    """Create the file, or resume it; the chunks left to run."""
    G, S = len(camp.grid()), camp.scenarios
    if resume:
        done, note = store.resume(path, camp)
        if note:
            (stream or sys.stderr).write(f"{note}\n")
        rows = store.read(path, "scenarios/success", "scenarios/failures")  # what the stopping rule needs
        success, failures = rows["scenarios/success"], rows["scenarios/failures"]
    else:
        if path.exists() and not force:
            raise ResultsError(f"{path} exists; use --resume to finish it or --force to overwrite it")
        store.create(path, camp)
        done, success, failures = np.zeros(G * S, bool), np.zeros(G * S, bool), np.zeros(G * S, np.int32)
    return Plan(camp, done, success, failures, chunk)


def _run(camp: Campaign, path: Path, plan: Plan, stream, executor, scheduler, n_workers) -> Path:
    """Run the pending chunks of ``plan`` into the file, then close its journal."""
    G, S = len(camp.grid()), camp.scenarios
    n_chunks = len(plan.pending)  # without a stopping rule: every chunk of the run
    prog = Progress(G * S, int(plan.done.sum()), stream, parallel_compile=executor == "dask")
    if n_chunks:
        prog.start(n_chunks if not camp.stop else None)
    try:
        if executor == "dask":
            results = executors.dask(camp, plan, scheduler, n_workers)
        else:
            results = executors.local(camp, plan)
        with _Stop() as stop:
            for j, (g, ids, o, p, compute_s, compile_s) in enumerate(results):
                store.write_chunk(path, camp, g, ids, o, p, compute_s)
                plan.mark(g, ids, o["success"], o["failures"])
                label = (
                    f"{j + 1}/{n_chunks} (grid {g})"
                    if not camp.stop
                    else f"{j + 1} (grid {g}: {plan.describe(g)})"
                )
                prog.update(len(ids), int(o["success"].sum()), label, compile_s)
                if stop.requested and plan.open:
                    prog.close()
                    results.close()  # stops the cluster (Dask) before leaving
                    raise SweepInterrupted(
                        f"interrupted: {j + 1} chunk(s) written to {path}; "
                        f"finish with: jaxplan sweep ... --resume"
                    )
    except ExecutorError as e:
        raise ResultsError(str(e)) from None
    finally:
        prog.stop()  # the compiling ticker, whatever ends the run
    prog.close()
    store.finish(path)
    return path
