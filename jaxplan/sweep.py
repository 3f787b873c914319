"""``jaxplan sweep``: a campaign run in chunks into one HDF5 results file.

Compute. Scenario ``s`` of grid point ``g`` is the pure function
``run_scenarios(camp, g, ids)``: its key ``fold_in(fold_in(key(seed), g), s)``
draws the dispersed values (``jaxplan.dispersions``), which replace the base
scenario's numbers inside the same compiled program that plans it, so the
values stored under ``params/`` are by construction the ones the planner used.
Scenarios are run in batches of exactly ``camp.batch`` (the last one padded by
repeating an id), one compiled program per grid point's static structure: the
bits do not depend on ``--chunk``, on an interruption or on the worker.

Write. The driver alone writes. A chunk (``--chunk`` scenarios of one grid
point) is computed with the file closed, then written: its rows, then its
``done`` flags, then the summary, then its retained trajectories, and the file
is flushed and closed again. SIGINT/SIGTERM stop the run after the chunk in
flight is written; ``--resume`` runs the chunks whose rows are not done.
"""

from __future__ import annotations

import hashlib
import math
import os
import signal
import sys
import time
from datetime import UTC, datetime
from pathlib import Path

import h5py
import jax
import jax.numpy as jnp
import numpy as np
import yaml

from . import __version__, planner
from . import dispersions as disp
from .campaign import Campaign
from .scenario import plan_params, plan_static, scenario_values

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
]

METRICS = (
    "delta_v",
    "t_arrival",
    "t_capture",
    "pos_error",
    "att_error_deg",
    "vel_error",
    "rate_error_deg_s",
    "min_manipulability",
    "peak_qd_frac",
    "peak_qdd_frac",
    "min_keep_out_h",
    "min_clearance",
    "fov_margin_deg",
    "ik_iters",
    "ik_residual",
    "saturation_frac",
)
TRAJECTORY = (
    "t_way",
    "q_way",
    "qd_way",
    "qd_cap",
    "ee_way",
    "grasp_way",
    "base_way",
    "base_vel_way",
    "station",
)
FORMAT = "jaxplan-results/1"


class ResultsError(Exception):
    """A results file that cannot be used (missing, corrupt, other config)."""


class SweepInterrupted(Exception):
    """SIGINT/SIGTERM: the run stopped after writing the chunks in flight."""


def wilson(k, n, z: float = 1.959963984540054):
    """95% Wilson score interval of k successes in n trials (arrays ok)."""
    k, n = np.asarray(k, float), np.asarray(n, float)
    with np.errstate(invalid="ignore", divide="ignore"):
        p = np.where(n > 0, k / n, np.nan)
        d = 1 + z * z / n
        c = (p + z * z / (2 * n)) / d
        h = z * np.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / d
    return c - h, c + h


# --------------------------------------------------------------------- compute

_COMPILED: dict = {}


def _signature(camp: Campaign, s) -> tuple:
    """What the compiled program of a grid point depends on besides traced numbers."""
    d = tuple(
        (k, v.dist, tuple(tuple(np.ravel(a).tolist()) for a in v.args)) for k, v in camp.dispersions.items()
    )
    g, pl, c = s.guidance, s.planner, s.capture
    return (
        plan_static(s),
        camp.batch,
        camp.seed,
        d,
        g.dt,
        g.t_max,
        g.adaptive,
        g.station_mode,
        pl.dt_int,
        c.window,
        c.fixed,
        s.arm.dh,
    )


def _program(camp: Campaign, s):
    sig = _signature(camp, s)
    fn = _COMPILED.get(sig)
    if fn is not None:
        return fn
    static = plan_static(s)
    dlist = list(camp.dispersions.items())
    seed = camp.seed

    def one(base, g, sid):
        k = disp.scenario_key(seed, g, sid)
        v = dict(base)
        drawn = {}
        for name, d in dlist:
            x = disp.draw(d, disp.dispersion_key(k, name), base[name].shape, base[name].dtype)
            v[name] = x
            drawn[name] = x
        o = planner.plan(plan_params(s, v), disp.planner_key(k), static)
        return o, drawn

    fn = jax.jit(jax.vmap(one, in_axes=(None, None, 0)))
    fn = _exported(fn, sig, s, camp.batch * _devices())
    _COMPILED[sig] = fn
    return fn


# ----------------------------------------------------------- program cache
#
# The persistent XLA cache saves the compilation but not the tracing and
# lowering before it (4-5 s of the planner program, issue 6). With the cache
# on, the traced program is also kept, serialised by ``jax.export`` next to
# the XLA entries: a later process deserialises it instead of tracing, and
# its compilation is then a cache hit. The key covers everything the program
# depends on: the signature, the package's source, jax and the platform.

try:
    jax.export.register_namedtuple_serialization(planner.Outcome, serialized_name="jaxplan.planner.Outcome")
except ValueError:  # already registered (a module reload)
    pass


def _lapack_ready() -> bool:
    """Bind jaxlib's LAPACK kernels, as lowering a linalg op does. A
    deserialised program calls them without lowering anything: unbound,
    jaxlib 0.9 crashes (SIGSEGV) instead of raising. Without this hook the
    program cache stays off."""
    if jax.default_backend() != "cpu":
        return True
    try:
        from jaxlib import lapack

        lapack.prepare_lapack_call("getrf_ffi", np.dtype(np.float64))
        return True
    except Exception:
        return False


def _source_hash() -> str:
    h = hashlib.sha256()
    for f in sorted(Path(__file__).parent.glob("*.py")):
        h.update(f.name.encode())
        h.update(f.read_bytes())
    return h.hexdigest()


def _exported(fn, sig, s, batch: int):
    """``fn``, or its exported form from (or saved to) the program cache."""
    d = jax.config.jax_compilation_cache_dir
    if not d or not _lapack_ready():
        return fn
    key = hashlib.sha256(
        repr(
            (
                sig,
                _source_hash(),
                jax.__version__,
                jax.default_backend(),
                jax.config.jax_enable_x64,
                jax.local_device_count(),
            )
        ).encode()
    ).hexdigest()[:32]
    path = Path(d) / "jaxplan-programs" / f"{key}.jaxexport"
    try:
        if path.exists():
            return jax.export.deserialize(bytearray(path.read_bytes())).call
        spec = (
            {
                k: jax.ShapeDtypeStruct(jnp.shape(v), jnp.asarray(v).dtype)
                for k, v in scenario_values(s).items()
            },
            jax.ShapeDtypeStruct((), jnp.int32),
            jax.ShapeDtypeStruct((batch,), jnp.int32, sharding=_sharding(batch)),
        )
        exp = jax.export.export(fn)(*spec)
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(f"{path.name}.{os.getpid()}.tmp")
        tmp.write_bytes(exp.serialize())
        os.replace(tmp, path)
        return exp.call
    except Exception:  # a damaged entry, no flatbuffers, an unexportable program: trace as usual
        return fn


def _devices() -> int:
    """Local devices the scenario axis is sharded over (``use_all_cores``)."""
    return jax.local_device_count()


def _sharding(n: int):
    """The scenario axis of a call of n scenarios split over the local
    devices, or None for one device."""
    devs = jax.local_devices()
    if len(devs) < 2 or n % len(devs):
        return None
    from jax.sharding import Mesh, NamedSharding, PartitionSpec

    return NamedSharding(Mesh(np.array(devs), ("scenarios",)), PartitionSpec("scenarios"))


def _shard(ids):
    sh = _sharding(ids.shape[0])
    return ids if sh is None else jax.device_put(ids, sh)


def run_scenarios(camp: Campaign, g: int, ids) -> tuple[dict, dict]:
    """Plan scenarios ``ids`` (any number) of grid point ``g``.

    Returns ``(outcome, params)``: numpy arrays with a leading axis of
    ``len(ids)``: every ``Outcome`` field, and the drawn value of every
    dispersed key. Pure in (campaign, g, ids).
    """
    ids = np.asarray(ids, dtype=np.int64)
    s = camp.grid()[g].scenario
    fn = _program(camp, s)
    base = {k: jnp.asarray(v) for k, v in scenario_values(s).items()}
    # One call plans `batch` scenarios per device: each device then runs the
    # same per-device program whatever their number, so the rows do not
    # depend on the machine (bit-identical to one device and to Dask workers).
    W = camp.batch * _devices()
    outs, pars = [], []
    for i0 in range(0, len(ids), W):
        part = ids[i0 : i0 + W]
        pad = np.concatenate([part, np.full(W - len(part), part[-1], np.int64)])
        o, d = fn(base, jnp.asarray(g, jnp.int32), _shard(jnp.asarray(pad, jnp.int32)))
        n = len(part)
        outs.append({k: np.asarray(x)[:n] for k, x in o._asdict().items()})
        pars.append({k: np.asarray(x)[:n] for k, x in d.items()})
    cat = {k: np.concatenate([o[k] for o in outs]) for k in outs[0]}
    pcat = {k: np.concatenate([p[k] for p in pars]) for k in pars[0]} if pars and pars[0] else {}
    return cat, pcat


# --------------------------------------------------------------------- file


def _create(path: Path, camp: Campaign) -> None:
    """Write a new, empty results file atomically (temp file + rename)."""
    grid = camp.grid()
    G, S = len(grid), camp.scenarios
    n = G * S
    tmp = path.with_name(path.name + ".tmp")
    path.parent.mkdir(parents=True, exist_ok=True)
    with h5py.File(tmp, "w") as f:
        f.attrs["format"] = FORMAT
        f.attrs["config"] = camp.resolved_yaml()
        f.attrs["config_hash"] = camp.config_hash()
        f.attrs["jaxplan_version"] = __version__
        f.attrs["jax_version"] = jax.__version__
        f.attrs["precision"] = "float64" if jax.config.jax_enable_x64 else "float32"
        f.attrs["seed"] = camp.seed
        f.attrs["created"] = datetime.now(UTC).isoformat(timespec="seconds")
        gg = f.create_group("grid")
        for k in camp.sweep:
            gg.create_dataset(k, data=np.asarray([gp.values[k] for gp in grid]))
        sc = f.create_group("scenarios")
        chunk = (min(n, 1024),)
        opts = dict(chunks=True, **_GZIP)
        sc.create_dataset(
            "grid_index", data=np.repeat(np.arange(G, dtype=np.int32), S), chunks=chunk, **_GZIP
        )
        sc.create_dataset(
            "scenario_index", data=np.tile(np.arange(S, dtype=np.int32), G), chunks=chunk, **_GZIP
        )
        sc.create_dataset("done", shape=(n,), dtype=np.int8, fillvalue=0, chunks=chunk, **_GZIP)
        sc.create_dataset("success", shape=(n,), dtype=np.int8, fillvalue=0, chunks=chunk, **_GZIP)
        fl = sc.create_dataset("failures", shape=(n,), dtype=np.int32, fillvalue=0, chunks=chunk, **_GZIP)
        fl.attrs["failure_bits"] = yaml.safe_dump(
            {k: b for k, (b, _) in planner.FAILURE_MODES.items()}, sort_keys=False
        )
        fl.attrs["serious"] = yaml.safe_dump([k for k, (_, s) in planner.FAILURE_MODES.items() if s])
        for m in METRICS:
            dt = np.int32 if m == "ik_iters" else np.float64
            sc.create_dataset(m, shape=(n,), dtype=dt, fillvalue=np.nan if dt is np.float64 else -1, **opts)
        sc.create_dataset("station", shape=(n, 3), dtype=np.float64, fillvalue=np.nan, **opts)
        sc.create_dataset("wall_s", shape=(n,), dtype=np.float64, fillvalue=np.nan, **opts)
        base = scenario_values(camp.scenario)
        for k in camp.dispersions:
            shp = base[k].shape
            sc.create_dataset(f"params/{k}", shape=(n, *shp), dtype=np.float64, fillvalue=np.nan, **opts)
        sm = f.create_group("summary")
        _write_summary(f, G, S)
        sm.attrs["grid_size"] = G
        f.create_group("trajectories")
    os.replace(tmp, path)


_GZIP = dict(compression="gzip", compression_opts=4, shuffle=True)


def summarise(grid_index, success, failures, done, G: int) -> dict:
    """The ``/summary`` columns implied by the per-scenario rows."""
    gi = np.asarray(grid_index)
    ok = np.asarray(done).astype(bool)
    succ = np.asarray(success).astype(bool) & ok
    fl = np.asarray(failures)
    n_done = np.bincount(gi[ok], minlength=G)
    n_succ = np.bincount(gi[succ], minlength=G)
    serious = ok & ((fl & planner.SERIOUS) != 0)
    minor = ok & ((fl & planner.MINOR) != 0)
    lo, hi = wilson(n_succ, n_done)
    with np.errstate(invalid="ignore", divide="ignore"):
        out = {
            "n_done": n_done.astype(np.int64),
            "n_success": n_succ.astype(np.int64),
            "success_rate": np.where(n_done > 0, n_succ / np.maximum(n_done, 1), np.nan),
            "success_ci_low": lo,
            "success_ci_high": hi,
            "serious_rate": np.where(
                n_done > 0, np.bincount(gi[serious], minlength=G) / np.maximum(n_done, 1), np.nan
            ),
            "minor_rate": np.where(
                n_done > 0, np.bincount(gi[minor], minlength=G) / np.maximum(n_done, 1), np.nan
            ),
        }
    for name, (bit, _) in planner.FAILURE_MODES.items():
        out[f"count/{name}"] = np.bincount(gi[ok & ((fl & bit) != 0)], minlength=G).astype(np.int64)
    return out


def _write_summary(f, G, S):
    sc = f["scenarios"]
    summ = summarise(sc["grid_index"][...], sc["success"][...], sc["failures"][...], sc["done"][...], G)
    sm = f.require_group("summary")
    for k, v in summ.items():
        if k in sm:
            sm[k][...] = v
        else:
            sm.create_dataset(k, data=v)


def open_results(path: str | Path, mode: str = "r") -> h5py.File:
    """Open a results file, with a clear ``ResultsError`` if it is not one."""
    path = Path(path)
    if not path.exists():
        raise ResultsError(f"{path}: no such results file")
    try:
        f = h5py.File(path, mode)
    except OSError as e:
        raise ResultsError(
            f"{path}: not a readable HDF5 file ({e.__class__.__name__}: {str(e).split('(')[0].strip()})"
        ) from None
    try:
        if f.attrs.get("format") != FORMAT or "scenarios" not in f or "done" not in f["scenarios"]:
            raise ResultsError(f"{path}: not a jaxplan results file (no '{FORMAT}' layout)")
    except ResultsError:
        f.close()
        raise
    except Exception as e:  # a damaged file can fail anywhere in h5py
        f.close()
        raise ResultsError(f"{path}: damaged results file ({e})") from None
    return f


def _write_chunk(path: Path, camp: Campaign, g: int, ids, out: dict, params: dict, wall: float) -> None:
    S, G = camp.scenarios, len(camp.grid())
    rows = g * S + np.asarray(ids)
    r0, r1 = int(rows[0]), int(rows[-1]) + 1
    assert np.array_equal(rows, np.arange(r0, r1))
    with h5py.File(path, "r+") as f:
        sc = f["scenarios"]
        sc["success"][r0:r1] = out["success"].astype(np.int8)
        sc["failures"][r0:r1] = out["failures"].astype(np.int32)
        for m in METRICS:
            sc[m][r0:r1] = out[m]
        sc["station"][r0:r1] = out["station"]
        sc["wall_s"][r0:r1] = wall / len(rows)
        for k, v in params.items():
            sc[f"params/{k}"][r0:r1] = v
        f.flush()
        sc["done"][r0:r1] = 1  # last: the rows above are complete
        f.flush()
        _write_summary(f, G, S)
        _retain(f, camp, g, rows, out)
        f.flush()


def _retain(f, camp: Campaign, g: int, rows, out: dict) -> None:
    """Append the trajectories of this chunk's retained scenarios to
    ``/trajectories/<g>`` (failures up to ``retain.failures``, successes up to
    ``retain.successes`` per grid point, in write order)."""
    grp = f["trajectories"].require_group(str(g))
    have = grp["row"][...] if "row" in grp else np.zeros(0, np.int64)
    have_succ = grp["success"][...].astype(bool) if "success" in grp else np.zeros(0, bool)
    n_fail, n_succ = int((~have_succ).sum()), int(have_succ.sum())
    succ = out["success"].astype(bool)
    pick = []
    for i in range(len(rows)):
        if rows[i] in have:
            continue
        if succ[i] and n_succ < camp.retain["successes"]:
            pick.append(i)
            n_succ += 1
        elif not succ[i] and n_fail < camp.retain["failures"]:
            pick.append(i)
            n_fail += 1
    if not pick:
        return
    pick = np.asarray(pick)
    cols = {"row": np.asarray(rows)[pick].astype(np.int64), "success": succ[pick].astype(np.int8)}
    cols["failures"] = out["failures"][pick].astype(np.int32)
    for k in TRAJECTORY:
        cols[k] = out[k][pick]
    for k, v in cols.items():
        if k not in grp:
            grp.create_dataset(k, data=v, maxshape=(None, *v.shape[1:]), chunks=True, **_GZIP)
        else:
            d = grp[k]
            n0 = d.shape[0]
            d.resize(n0 + len(v), axis=0)
            d[n0:] = v


# --------------------------------------------------------------------- driver


class _Stop:
    """SIGINT/SIGTERM handler: stop after the chunk in flight is written."""

    def __init__(self):
        self.requested = False
        self.old = {}

    def __enter__(self):
        def handler(signum, frame):
            if self.requested:  # a second signal: leave now (the file is closed between writes)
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


class _Progress:
    def __init__(self, total: int, done: int, stream=None):
        self.stream = stream or sys.stderr
        self.tty = self.stream.isatty()
        self.total, self.done0, self.done = total, done, done
        self.succ = 0
        self.n = 0
        self.t0 = time.perf_counter()

    def update(self, n: int, n_succ: int, label: str):
        self.done += n
        self.n += n
        self.succ += n_succ
        dt = time.perf_counter() - self.t0
        rate = self.n / dt if dt > 0 else float("nan")
        eta = (self.total - self.done) / rate if rate > 0 else float("nan")
        sr = 100.0 * self.succ / max(self.n, 1)
        eta_s = time.strftime("%H:%M:%S", time.gmtime(eta)) if math.isfinite(eta) else "--:--:--"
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


_WORKER_CAMPAIGNS: dict = {}


def _chunk_task(config_yaml: str, g: int, ids):
    """A chunk as a pure function of (resolved config, grid point, ids), for a
    Dask worker: rebuilds the campaign (once per worker process), plans."""
    import jaxplan

    jaxplan.enable_x64()
    if not os.environ.get("JAXPLAN_NO_CACHE"):
        jaxplan.enable_compile_cache()
    camp = _WORKER_CAMPAIGNS.get(config_yaml)
    if camp is None:
        from .campaign import campaign_from_dict

        camp = campaign_from_dict(yaml.safe_load(config_yaml))
        _WORKER_CAMPAIGNS[config_yaml] = camp
    t0 = time.perf_counter()
    o, p = run_scenarios(camp, g, ids)
    return g, np.asarray(ids), o, p, time.perf_counter() - t0


def _dask_results(camp: Campaign, todo, scheduler: str | None, n_workers: int | None):
    """Yield finished chunks from a Dask cluster, in completion order.

    ``scheduler``: the address of a running scheduler; None starts a
    ``LocalCluster`` of spawned worker processes with one thread each. Lost
    or failed tasks are retried twice.
    """
    try:
        from dask.distributed import Client, LocalCluster, as_completed
    except ImportError:
        raise ResultsError("--executor dask needs dask.distributed: pip install 'jaxplan[dask]'") from None
    import dask

    cluster = None
    with dask.config.set({"distributed.worker.multiprocessing-method": "spawn"}):
        if scheduler:
            client = Client(scheduler)
        else:
            cluster = LocalCluster(
                n_workers=n_workers or max(1, (os.cpu_count() or 2)),
                threads_per_worker=1,
                processes=True,
                dashboard_address=None,
            )
            client = Client(cluster)
    try:
        cfg = camp.resolved_yaml()
        futures = [client.submit(_chunk_task, cfg, g, ids, retries=2, pure=False) for g, ids in todo]
        for fut in as_completed(futures):
            yield fut.result()
            fut.release()
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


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
    ``resume``), is missing or damaged (``resume``) or belongs to another
    configuration, and ``SweepInterrupted`` after SIGINT/SIGTERM (the file
    then holds every chunk finished so far).
    """
    path = Path(out or camp.output)
    chunk = int(chunk or camp.batch * (_devices() if executor == "local" else 1))
    if chunk < 1:
        raise ValueError("chunk must be >= 1")
    grid = camp.grid()
    G, S = len(grid), camp.scenarios
    if resume:
        with open_results(path) as f:
            h = f.attrs.get("config_hash")
            if h != camp.config_hash():
                raise ResultsError(
                    f"{path}: written by a different configuration (hash {str(h)[:12]}…, this campaign "
                    f"{camp.config_hash()[:12]}…); refusing to resume. Use --force to start again"
                )
            done = f["scenarios"]["done"][...].astype(bool)
    else:
        if path.exists() and not force:
            raise ResultsError(f"{path} exists; use --resume to finish it or --force to overwrite it")
        _create(path, camp)
        done = np.zeros(G * S, bool)

    todo = []
    for g in range(G):
        for s0 in range(0, S, chunk):
            ids = np.arange(s0, min(s0 + chunk, S))
            if not done[g * S + ids].all():
                todo.append((g, ids))
    prog = _Progress(G * S, int(done.sum()), stream)

    def local():
        for g, ids in todo:
            t0 = time.perf_counter()
            o, p = run_scenarios(camp, g, ids)
            yield g, ids, o, p, time.perf_counter() - t0

    if executor == "dask":
        results = _dask_results(camp, todo, scheduler, n_workers)
    elif executor == "local":
        results = local()
    else:
        raise ValueError(f"executor must be 'local' or 'dask', not {executor!r}")
    with _Stop() as stop:
        for j, (g, ids, o, p, wall) in enumerate(results):
            _write_chunk(path, camp, g, ids, o, p, wall)
            prog.update(len(ids), int(o["success"].sum()), f"{j + 1}/{len(todo)} (grid {g})")
            if stop.requested and j + 1 < len(todo):
                prog.close()
                results.close()  # stops the cluster (Dask) before leaving
                raise SweepInterrupted(
                    f"interrupted: {j + 1} of {len(todo)} chunks written to {path}; "
                    f"finish with: jaxplan sweep ... --resume"
                )
    prog.close()
    return path


def grid_scenario(camp: Campaign, g: int):
    """The ``Scenario`` of grid point g (base + swept values)."""
    return camp.grid()[g].scenario


def scenario_of_row(camp: Campaign, f: h5py.File, row: int):
    """The full ``Scenario`` of one stored row: its grid point with the stored
    dispersed values applied (for re-planning a scenario from the file)."""
    from .scenario import set_value

    g = int(f["scenarios"]["grid_index"][row])
    s = grid_scenario(camp, g)
    for k in camp.dispersions:
        v = np.asarray(f["scenarios"][f"params/{k}"][row])
        s = set_value(s, k, _tuples(v.tolist()) if v.ndim else float(v))
    return s


def _tuples(x):
    return tuple(_tuples(y) for y in x) if isinstance(x, list) else float(x)


def load(path: str | Path):
    """The per-scenario table of a results file as a pandas ``DataFrame``.

    One row per scenario (done or not; see the ``done`` column), with
    ``grid_index``, ``scenario_index``, ``success``, ``failures``, the metrics,
    one boolean column per failure mode, the swept values of the row's grid
    point (``sweep.<key>``), and every dispersed value (``params.<key>``,
    vectors split into ``params.<key>[i]`` columns). The campaign's resolved
    configuration is in ``df.attrs["config"]``, the summary in
    ``df.attrs["summary"]`` (a DataFrame, one row per grid point).
    """
    import pandas as pd

    with open_results(path) as f:
        sc = f["scenarios"]
        cols = {k: sc[k][...] for k in ("grid_index", "scenario_index", "done", "success", "failures")}
        cols["done"] = cols["done"].astype(bool)
        cols["success"] = cols["success"].astype(bool)
        for m in (*METRICS, "wall_s"):
            cols[m] = sc[m][...]
        st = sc["station"][...]
        for i in range(3):
            cols[f"station[{i}]"] = st[:, i]
        for name, (bit, _) in planner.FAILURE_MODES.items():
            cols[name] = (cols["failures"] & bit) != 0
        gi = cols["grid_index"]
        for k in f["grid"]:
            cols[f"sweep.{k}"] = f["grid"][k][...][gi]
        if "params" in sc:

            def visit(name, obj):
                if isinstance(obj, h5py.Dataset):
                    v = obj[...]
                    if v.ndim == 1:
                        cols[f"params.{name}"] = v
                    else:
                        flat = v.reshape(len(v), -1)
                        for i in range(flat.shape[1]):
                            idx = np.unravel_index(i, v.shape[1:])
                            cols[f"params.{name}[{','.join(map(str, idx))}]"] = flat[:, i]

            sc["params"].visititems(visit)
        df = pd.DataFrame(cols)
        df.attrs["config"] = f.attrs["config"]
        keys = _summary_keys(f)
        first = ["n_done", "n_success", "success_rate", "success_ci_low", "success_ci_high"]
        first += ["serious_rate", "minor_rate"]
        order = [k for k in first if k in keys] + [k for k in keys if k not in first]
        summ = pd.DataFrame({k: f["summary"][k][...] for k in order})
        for k in f["grid"]:
            summ.insert(0, k, f["grid"][k][...])
        df.attrs["summary"] = summ
    return df


def _summary_keys(f):
    keys = []
    f["summary"].visititems(lambda n, o: keys.append(n) if isinstance(o, h5py.Dataset) else None)
    return keys
