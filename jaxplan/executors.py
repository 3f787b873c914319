"""Where the chunks of a campaign are computed: in this process (``local``)
or on a Dask cluster (``dask``).

An executor takes a plan (``stopping.Plan``): its ``take()`` gives the
chunks ``(grid point, scenario ids)`` that may run now, and a finished chunk
marked by the driver may open more (the next block of a grid point under a
stopping rule). The executor yields each finished one as ``(g, ids, outcome, params, compute_s,
compile_s)``: the arrays of ``program.run_scenarios``, the seconds it took
less compilation, and the seconds spent compiling. It never writes the
results file: the driver does (``jaxplan.sweep``).
"""

from __future__ import annotations

import os
import time

import numpy as np
import yaml

from ._util import codegen_flags, explicit_xla_flags
from .campaign import Campaign
from .program import compile_seconds, run_scenarios

__all__ = ["local", "dask", "ExecutorError"]


class ExecutorError(Exception):
    """An executor that cannot run here (a missing optional dependency)."""


def _timed(camp: Campaign, g: int, ids):
    t0, c0 = time.perf_counter(), compile_seconds()
    o, p = run_scenarios(camp, g, ids)
    c = compile_seconds() - c0
    return g, np.asarray(ids), o, p, max(0.0, time.perf_counter() - t0 - c), c


def local(camp: Campaign, plan):
    """The chunks in order, in this process (every local device)."""
    while chunks := plan.take():
        for g, ids in chunks:
            yield _timed(camp, g, ids)


_WORKER_CAMPAIGNS: dict = {}


def _chunk_task(config_yaml: str, g: int, ids, codegen: str):
    """A chunk as a pure function of (resolved config, grid point, ids), for a
    Dask worker: rebuilds the campaign (once per worker process), plans.

    ``codegen``: the driver's ``_util.codegen_flags()``. A worker whose XLA
    compiles otherwise (another ``XLA_FLAGS``: its rows would differ in
    their last bits) refuses the chunk with one message."""
    import jaxplan

    if codegen_flags() != codegen:
        raise ExecutorError(
            f"a Dask worker's XLA_FLAGS ({os.environ.get('XLA_FLAGS', '')!r}) make XLA compile otherwise "
            f"than the driver's ({codegen!r}): its rows would differ in their last bits; "
            "start the workers with the driver's XLA_FLAGS"
        )
    jaxplan.enable_x64()
    if not os.environ.get("JAXPLAN_NO_CACHE"):
        jaxplan.enable_compile_cache()
    camp = _WORKER_CAMPAIGNS.get(config_yaml)
    if camp is None:
        from .campaign import campaign_from_dict

        camp = campaign_from_dict(yaml.safe_load(config_yaml))
        _WORKER_CAMPAIGNS[config_yaml] = camp
    return _timed(camp, g, ids)


def dask(camp: Campaign, plan, scheduler: str | None = None, n_workers: int | None = None):
    """The chunks from a Dask cluster, in completion order.

    ``scheduler``: the address of a running scheduler; None starts a
    ``LocalCluster`` of spawned worker processes with one thread each. Lost
    or failed tasks are retried twice.
    """
    try:
        from dask.distributed import Client, LocalCluster, as_completed
    except ImportError:
        raise ExecutorError("--executor dask needs dask.distributed: pip install 'jaxplan[dask]'") from None
    import dask as _dask

    cluster = None
    with _dask.config.set({"distributed.worker.multiprocessing-method": "spawn"}):
        if scheduler:
            client = Client(scheduler)
        else:
            # The workers' XLA compiles as this process's did, even where
            # this backend started before jaxplan could set its flags.
            cluster = LocalCluster(
                n_workers=n_workers or max(1, (os.cpu_count() or 2)),
                threads_per_worker=1,
                processes=True,
                dashboard_address=None,
                env={"XLA_FLAGS": explicit_xla_flags()},
            )
            client = Client(cluster)
    try:
        cfg = camp.resolved_yaml()
        codegen = codegen_flags()

        def submit():
            return [
                client.submit(_chunk_task, cfg, g, ids, codegen, retries=2, pure=False)
                for g, ids in plan.take()
            ]

        ac = as_completed(submit())
        for fut in ac:
            yield fut.result()  # the driver marks it in the plan before the next step
            fut.release()
            for f in submit():
                ac.add(f)
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
