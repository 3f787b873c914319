"""The results file: the HDF5 layout of SPEC §3.3, its write-ahead journal, and
every read of it.

Owns the names (``/grid``, ``/scenarios``, ``/summary``, ``/trajectories``),
the creation of a file, the writing of a finished chunk, the retained
trajectories, resume and repair, and the readers (``open_results``, ``read``,
``attributes``, ``load``, ``scenario_of_row``) that ``report``, the notebooks
and the tests use. Only the driver process writes.

Crash safety. HDF5 promises nothing about a file whose writer dies in the
middle of a write: a compressed chunk left half-rewritten can take rows
finished long before with it. So every finished chunk goes first to a
write-ahead journal, ``<file>.journal/``, one ``.npz`` file per chunk,
written to a temporary name, flushed to disk and renamed into place (a rename
is atomic on POSIX). Only then is it applied to the HDF5 file, between the
creation and the removal of the marker ``<file>.journal/DIRTY``, and the file
is closed and flushed to disk before the marker goes. On ``--resume``:

- a file without the marker is intact; journalled chunks not yet applied
  (a kill after the rename, before the marker) are applied;
- a file with the marker, or one that does not open, is rebuilt from the
  journal alone: a new empty file from the campaign, every journalled chunk
  applied, then an atomic rename over the damaged one.

One writer. A sweep (``sweep.run_sweep``) takes the file's writer lock
(``writer_lock``): an exclusive ``flock`` on ``<file>.lock``, held on an
open descriptor for as long as the process writes, with the holder's process
id, host and start time written in the file. (``flock``, not ``lockf``: a
POSIX record lock is dropped when the process closes *any* descriptor of the
file, as reading the holder's name would. On NFS, Linux emulates ``flock``
with the server's byte-range locks, so a writer on another host is refused
too, unless the mount has ``local_lock=flock`` or ``nolock``; the holder
never opens the lock file a second time, so the emulation's POSIX semantics
do not drop it.) A second writer (a retried cluster job, a ``--resume`` from
another shell) finds the lock held and is refused at once, before it touches
the results file, its journal or the lock's contents. The lock belongs to
the open descriptor, so the operating system (or, on NFS, the lock manager)
drops it when the holder dies, SIGKILL included: a ``.lock`` file left
behind by a dead process holds no lock, and the next writer simply takes it.
Staleness is never guessed from process ids or ages.

The guarantee: every chunk whose journal entry was renamed into place
survives any kill, power loss included, and a resumed file is bit-identical
to an uninterrupted one (except the ``wall`` columns). When the last chunk is
applied the journal is removed: a finished file is never written again.

Retained trajectories are a function of the campaign alone: the
``retain.failures`` lowest-index failures and the ``retain.successes``
lowest-index successes of each grid point, stored in row order; a lower row
replaces a higher one as chunks arrive, whatever their order.
"""

from __future__ import annotations

import contextlib
import fcntl
import os
import shutil
import socket
from datetime import UTC, datetime
from pathlib import Path

import h5py
import jax
import numpy as np
import yaml

from . import __version__, planner, stopping
from .campaign import Campaign
from .scenario import scenario_values, set_value
from .stats import wilson

__all__ = [
    "FORMAT",
    "METRICS",
    "PLANNED",
    "estimated_keys",
    "writer_lock",
    "TRAJECTORY",
    "ResultsError",
    "wilson",
    "summarise",
    "create",
    "resume",
    "write_chunk",
    "finish",
    "open_results",
    "read",
    "values",
    "grid_values",
    "attributes",
    "load",
    "scenario_of_row",
    "grid_scenario",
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
    "peak_tau_frac",
    "peak_base_force_frac",
    "peak_base_torque_frac",
    "peak_base_drift_deg",
    "min_keep_out_h",
    "min_clearance",
    "fov_margin_deg",
    "ik_iters",
    "ik_residual",
    "saturation_frac",
)
# Outcome columns of a campaign with a knowledge: section (SPEC §2.6): the
# capture errors as planned (against the last estimate's grasp frame) and the
# re-plans (``program.PLANNED``).
PLANNED = (
    "planned_pos_error",
    "planned_att_error_deg",
    "planned_vel_error",
    "planned_rate_error_deg_s",
    "replans",
    "replans_kept",
)
TRAJECTORY = (
    "t_way",
    "q_way",
    "qd_way",
    "qd_cap",
    "jerk_window",
    "ee_way",
    "grasp_way",
    "base_way",
    "base_vel_way",
    "station",
)
FORMAT = "jaxplan-results/1"
_GZIP = dict(compression="gzip", compression_opts=4, shuffle=True)


class ResultsError(Exception):
    """A results file that cannot be used (missing, corrupt, other config)."""


def estimated_keys(camp: Campaign) -> list:
    """The keys under ``params/`` (and, with knowledge, ``estimate/``): every
    dispersed or estimated key."""
    return list(camp.dispersions) + [k for k in camp.knowledge if k not in camp.dispersions]


def _metrics(camp: Campaign) -> tuple:
    return (*METRICS, *PLANNED) if camp.knowledge else METRICS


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


# -------------------------------------------------------------- writer lock


def _lock_path(path: Path) -> Path:
    return path.with_name(path.name + ".lock")


def _holder(fd: int) -> str:
    """'process P on host H (since T)' from a held lock file's contents."""
    try:
        text = os.pread(fd, 4096, 0).decode(errors="replace")
        info = yaml.safe_load(text) or {}
        return f"process {info['pid']} on host {info['host']} (since {info['since']})"
    except Exception:  # the holder is between taking the lock and writing its name
        return "another process"


@contextlib.contextmanager
def writer_lock(path: str | Path):
    """Hold the one-writer lock of the results file ``path`` (see the module
    docstring); raise ``ResultsError`` at once if another process holds it.

    The lock file is removed when the holder is done. A writer that takes
    the lock checks that the name still leads to the file it locked: one
    that opened the file just before the previous holder removed it would
    otherwise lock a file nobody else can see."""
    lp = _lock_path(Path(path))
    try:
        lp.parent.mkdir(parents=True, exist_ok=True)
        fd = _take(path, lp)
    except OSError as e:  # not the lock held by another writer: a file system that cannot lock
        raise ResultsError(f"{path}: cannot take the writer lock {lp} ({e.strerror or e})") from None
    try:
        me = {
            "pid": os.getpid(),
            "host": socket.gethostname(),
            "since": datetime.now(UTC).isoformat(timespec="seconds"),
        }
        os.ftruncate(fd, 0)
        os.pwrite(fd, yaml.safe_dump(me, sort_keys=False).encode(), 0)
        yield
    finally:
        with contextlib.suppress(OSError):
            os.unlink(lp)
        os.close(fd)  # releases the lock


def _take(path, lp: Path) -> int:
    """The descriptor of ``lp``, locked; ``ResultsError`` if another holds it."""
    while True:
        fd = os.open(lp, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            same = os.path.samestat(os.fstat(fd), os.stat(lp))
        except BlockingIOError:  # EWOULDBLOCK: another descriptor holds the lock
            who = _holder(fd)
            os.close(fd)
            raise ResultsError(
                f"{path} is being written by {who}; wait for it to finish, or stop it "
                f"(then finish the file with --resume)"
            ) from None
        except FileNotFoundError:  # the previous holder removed the name: lock the new file
            same = False
        except OSError:
            os.close(fd)
            raise
        if same:
            return fd
        os.close(fd)


# ------------------------------------------------------------------ journal


def _journal(path: Path) -> Path:
    return path.with_name(path.name + ".journal")


def _fsync(p: Path) -> None:
    fd = os.open(p, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _atomic_write(p: Path, write) -> None:
    """``write(file)`` to a temporary name, flushed to disk, renamed to p."""
    tmp = p.with_name(f".{p.name}.{os.getpid()}.tmp")
    with open(tmp, "wb") as fh:
        write(fh)
        fh.flush()
        os.fsync(fh.fileno())
    os.replace(tmp, p)
    _fsync(p.parent)


def _entries(j: Path) -> list[Path]:
    return sorted(j.glob("g*.npz")) if j.is_dir() else []


def _entry_name(g: int, ids) -> str:
    return f"g{g:06d}-s{int(ids[0]):09d}.npz"


def _read_entry(p: Path) -> dict:
    with np.load(p, allow_pickle=False) as z:
        return {k: z[k] for k in z.files}


def _pause() -> None:
    """Test hook: ``JAXPLAN_TEST_WRITE_PAUSE`` seconds between the datasets
    of a write, so that a test can send a kill inside the write window."""
    s = os.environ.get("JAXPLAN_TEST_WRITE_PAUSE")
    if s:
        import time

        time.sleep(float(s))


# --------------------------------------------------------------------- write


def _new_file(path: Path, camp: Campaign) -> None:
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
        for k in camp.sweep:  # an unset re-plan period (null) is stored as NaN
            vals = [np.nan if gp.values[k] is None else gp.values[k] for gp in grid]
            arr = np.asarray(vals, dtype=float if k == "replan.every" else None)
            if arr.dtype.kind == "U":  # a swept choice (planner.sampling, ...): UTF-8 strings
                arr = arr.astype(object)
                gg.create_dataset(k, data=arr, dtype=h5py.string_dtype())
            else:
                gg.create_dataset(k, data=arr)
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
        for m in _metrics(camp):
            dt = np.int32 if m in ("ik_iters", "replans", "replans_kept") else np.float64
            sc.create_dataset(m, shape=(n,), dtype=dt, fillvalue=np.nan if dt is np.float64 else -1, **opts)
        sc.create_dataset("station", shape=(n, 3), dtype=np.float64, fillvalue=np.nan, **opts)
        sc.create_dataset("wall_s", shape=(n,), dtype=np.float64, fillvalue=np.nan, **opts)
        base = scenario_values(camp.scenario)
        for k in estimated_keys(camp):
            shp = base[k].shape
            for grp in ("params", "estimate") if camp.knowledge else ("params",):
                sc.create_dataset(f"{grp}/{k}", shape=(n, *shp), dtype=np.float64, fillvalue=np.nan, **opts)
        sm = f.create_group("summary")
        _write_summary(f, camp)
        sm.attrs["grid_size"] = G
        f.create_group("trajectories")
    _fsync(tmp)
    os.replace(tmp, path)


def create(path: str | Path, camp: Campaign) -> Path:
    """A new, empty results file for ``camp`` at ``path`` (replacing any file
    there) and an empty journal beside it."""
    path = Path(path)
    j = _journal(path)
    shutil.rmtree(j, ignore_errors=True)
    _new_file(path, camp)
    j.mkdir()
    _atomic_write(j / "config_hash", lambda fh: fh.write(camp.config_hash().encode()))
    return path


def _write_summary(f, camp: Campaign):
    sc = f["scenarios"]
    done, success, failures = sc["done"][...], sc["success"][...], sc["failures"][...]
    summ = summarise(sc["grid_index"][...], success, failures, done, len(camp.grid()))
    if camp.stop:  # why each grid point stopped, and after how many rows (jaxplan.stopping)
        summ["stop_reason"], summ["stop_n"] = stopping.state(camp, done, success, failures)
    sm = f.require_group("summary")
    for k, v in summ.items():
        if k in sm:
            sm[k][...] = v
        else:
            sm.create_dataset(k, data=v)
    if camp.stop and "codes" not in sm["stop_reason"].attrs:
        sm["stop_reason"].attrs["codes"] = yaml.safe_dump(stopping.REASONS)


def _lowest(rows, success, n_fail: int, n_succ: int) -> np.ndarray:
    """Indices (into ``rows``, ascending row) of the n_fail lowest-row failures
    and n_succ lowest-row successes."""
    order = np.argsort(rows, kind="stable")
    s = np.asarray(success, bool)[order]
    keep = np.concatenate([order[~s][:n_fail], order[s][:n_succ]])
    return keep[np.argsort(np.asarray(rows)[keep], kind="stable")]


def _entry(camp: Campaign, g: int, ids, out: dict, params: dict, wall: float) -> dict:
    """A finished chunk as a journal entry: its rows, its parameters, and the
    trajectories of its retention candidates."""
    rows = g * camp.scenarios + np.asarray(ids, np.int64)
    e = {"g": np.int64(g), "ids": np.asarray(ids, np.int64), "wall": np.float64(wall)}
    e["o:success"] = np.asarray(out["success"]).astype(np.int8)
    e["o:failures"] = np.asarray(out["failures"]).astype(np.int32)
    for m in (*_metrics(camp), "station"):
        e[f"o:{m}"] = np.asarray(out[m])
    for k, v in params.items():
        e[f"p:{k}"] = np.asarray(v)
    for k, v in out.items():
        if k.startswith("estimate/"):
            e[f"e:{k[len('estimate/') :]}"] = np.asarray(v)
    pick = _lowest(rows, e["o:success"], camp.retain["failures"], camp.retain["successes"])
    e["t:row"] = rows[pick]
    e["t:success"] = e["o:success"][pick]
    e["t:failures"] = e["o:failures"][pick]
    for k in TRAJECTORY:
        e[f"t:{k}"] = np.asarray(out[k])[pick]
    return e


def _apply(f, camp: Campaign, e: dict, summary: bool = True) -> None:
    """Write one journal entry into an open file: rows, then ``done``, then
    the summary, then the retained trajectories."""
    g, ids = int(e["g"]), e["ids"]
    r0 = g * camp.scenarios + int(ids[0])
    r1 = r0 + len(ids)
    sc = f["scenarios"]
    sc["success"][r0:r1] = e["o:success"]
    sc["failures"][r0:r1] = e["o:failures"]
    for m in (*_metrics(camp), "station"):
        sc[m][r0:r1] = e[f"o:{m}"]
        _pause()
    sc["wall_s"][r0:r1] = float(e["wall"]) / len(ids)
    for k in e:
        if k.startswith("p:"):
            sc[f"params/{k[2:]}"][r0:r1] = e[k]
        elif k.startswith("e:"):
            sc[f"estimate/{k[2:]}"][r0:r1] = e[k]
    sc["done"][r0:r1] = 1
    if summary:
        _write_summary(f, camp)
    _retain(f, camp, g, {k[2:]: v for k, v in e.items() if k.startswith("t:")})


def _retain(f, camp: Campaign, g: int, new: dict) -> None:
    """Merge a chunk's candidates into ``/trajectories/<g>``: the lowest-row
    failures and successes up to ``retain``, in row order."""
    grp = f["trajectories"].require_group(str(g))
    if not len(new["row"]):
        return
    have = {k: grp[k][...] for k in new} if "row" in grp else None
    cols = new if have is None else {k: np.concatenate([have[k], new[k]]) for k in new}
    _, first = np.unique(cols["row"], return_index=True)  # a replayed chunk: no duplicates
    cols = {k: v[first] for k, v in cols.items()}
    keep = _lowest(cols["row"], cols["success"], camp.retain["failures"], camp.retain["successes"])
    cols = {k: v[keep] for k, v in cols.items()}
    if have is not None and np.array_equal(cols["row"], have["row"]):
        return
    cap = max(1, min(64, camp.retain["failures"] + camp.retain["successes"]))
    for k, v in cols.items():
        if k not in grp:
            grp.create_dataset(k, data=v, maxshape=(None, *v.shape[1:]), chunks=(cap, *v.shape[1:]), **_GZIP)
        else:
            grp[k].resize(len(v), axis=0)
            grp[k][...] = v
        _pause()


def _apply_entries(path: Path, camp: Campaign, entries: list[dict]) -> None:
    """Apply journal entries to the file, inside the DIRTY marker."""
    if not entries:
        return
    j = _journal(path)
    dirty = j / "DIRTY"
    _atomic_write(dirty, lambda fh: None)
    with h5py.File(path, "r+") as f:
        for i, e in enumerate(entries):
            _apply(f, camp, e, summary=i == len(entries) - 1)
    _fsync(path)
    dirty.unlink()
    _fsync(j)


def write_chunk(path: str | Path, camp: Campaign, g: int, ids, out: dict, params: dict, wall: float) -> None:
    """Journal a finished chunk (durably), then apply it to the file."""
    path = Path(path)
    ids = np.asarray(ids, np.int64)
    assert np.array_equal(ids, np.arange(ids[0], ids[0] + len(ids)))
    e = _entry(camp, g, ids, out, params, wall)
    j = _journal(path)
    if not (j / "config_hash").exists():  # a file from before the journal, resumed
        j.mkdir(exist_ok=True)
        _atomic_write(j / "config_hash", lambda fh: fh.write(camp.config_hash().encode()))
    _atomic_write(j / _entry_name(g, ids), lambda fh: np.savez(fh, **e))
    _apply_entries(path, camp, [e])


def finish(path: str | Path) -> None:
    """The file is complete: remove its journal."""
    shutil.rmtree(_journal(Path(path)), ignore_errors=True)


def resume(path: str | Path, camp: Campaign) -> tuple[np.ndarray, str | None]:
    """Make ``path`` consistent with its journal for a resumed run.

    Returns ``(done, note)``: the rows already done, and a line saying what
    was repaired (None if nothing was). Raises ``ResultsError`` for a file
    that is missing, of another configuration, or damaged with no journal to
    rebuild it from.
    """
    path = Path(path)
    j = _journal(path)
    if not path.exists():
        raise ResultsError(f"{path}: no such results file")
    for t in j.glob(".*.tmp") if j.is_dir() else ():
        t.unlink()  # an entry whose write was cut short: its chunk is run again
    damaged = None
    if (j / "DIRTY").exists():
        damaged = "a write was cut short"
    else:
        try:
            with open_results(path) as f:
                h = f.attrs.get("config_hash")
                done = f["scenarios"]["done"][...].astype(bool)
        except ResultsError as e:
            if "not a jaxplan results file" in str(e):
                raise
            damaged = str(e).split(": ", 1)[-1]
        except Exception as e:  # a damaged file can fail anywhere in h5py
            damaged = f"unreadable ({e.__class__.__name__})"
    if damaged is None:
        if h != camp.config_hash():
            raise ResultsError(
                f"{path}: written by a different configuration (hash {str(h)[:12]}…, this campaign "
                f"{camp.config_hash()[:12]}…); refusing to resume. Use --force to start again"
            )
        missing = []
        for p in _entries(j):
            e = _read_entry(p)
            r0 = int(e["g"]) * camp.scenarios + int(e["ids"][0])
            if not done[r0 : r0 + len(e["ids"])].all():
                missing.append(e)
        _apply_entries(path, camp, missing)
        for e in missing:
            r0 = int(e["g"]) * camp.scenarios + int(e["ids"][0])
            done[r0 : r0 + len(e["ids"])] = True
        note = f"applied {len(missing)} journalled chunk(s) to {path}" if missing else None
        return done, note
    if not (j / "config_hash").exists():
        raise ResultsError(
            f"{path}: damaged results file ({damaged}) and no journal beside it to rebuild it from; "
            f"start again with --force"
        )
    h = (j / "config_hash").read_text().strip()
    if h != camp.config_hash():
        raise ResultsError(
            f"{path}: written by a different configuration (hash {h[:12]}…, this campaign "
            f"{camp.config_hash()[:12]}…); refusing to resume. Use --force to start again"
        )
    _atomic_write(j / "DIRTY", lambda fh: None)  # stays until the rebuilt file is in place
    tmp = path.with_name(path.name + ".rebuild")
    _new_file(tmp, camp)
    entries = [_read_entry(p) for p in _entries(j)]
    with h5py.File(tmp, "r+") as f:
        for i, e in enumerate(entries):
            _apply(f, camp, e, summary=i == len(entries) - 1)
    _fsync(tmp)
    os.replace(tmp, path)
    _fsync(path.parent)
    (j / "DIRTY").unlink()
    done = np.zeros(len(camp.grid()) * camp.scenarios, bool)
    for e in entries:
        r0 = int(e["g"]) * camp.scenarios + int(e["ids"][0])
        done[r0 : r0 + len(e["ids"])] = True
    return done, f"repaired {path} ({damaged}): rebuilt from {len(entries)} journalled chunk(s)"


# ---------------------------------------------------------------------- read


def open_results(path: str | Path, mode: str = "r") -> h5py.File:
    """Open a results file, with a clear ``ResultsError`` if it is not one."""
    path = Path(path)
    if not path.exists():
        raise ResultsError(f"{path}: no such results file")
    if mode == "r" and (_journal(path) / "DIRTY").exists():
        raise ResultsError(
            f"{path}: a write is in progress or was cut short, so the file may be damaged; "
            f"once no sweep writes it, repair it with: jaxplan sweep CAMPAIGN.yaml -o {path} --resume"
        )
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


def values(ds: h5py.Dataset) -> np.ndarray:
    """A dataset's values, strings (a swept choice under ``grid/``) as a
    fixed-width ``str`` array (its bytes are its characters, so files compare
    by ``tobytes`` as for numbers)."""
    if h5py.check_string_dtype(ds.dtype) is not None:
        return ds.asstr()[...].astype(str)
    return ds[...]


def grid_values(f: h5py.File) -> dict[str, np.ndarray]:
    """The swept keys of an open results file and their value at each grid point."""
    return {k: values(f["grid"][k]) for k in f["grid"]}


def read(path: str | Path, *names: str) -> dict[str, np.ndarray]:
    """Every dataset of a results file, by its path (``scenarios/delta_v``,
    ``trajectories/0/q_way``, ...), or only the ones named; strings as ``str``."""
    out = {}
    with open_results(path) as f:
        if names:
            return {n: values(f[n]) for n in names}
        f.visititems(lambda n, o: out.__setitem__(n, values(o)) if isinstance(o, h5py.Dataset) else None)
    return out


def attributes(path: str | Path, name: str = "/") -> dict:
    """The attributes of the root (or of the group or dataset ``name``)."""
    with open_results(path) as f:
        return {k: (v.item() if hasattr(v, "item") else v) for k, v in f[name].attrs.items()}


def grid_scenario(camp: Campaign, g: int):
    """The ``Scenario`` of grid point g (base + swept values)."""
    return camp.grid()[g].scenario


def scenario_of_row(camp: Campaign, f, row: int):
    """The full ``Scenario`` of one stored row: its grid point with the stored
    dispersed values applied (for re-planning a scenario from the file).
    ``f``: an open results file, or its path."""
    if not isinstance(f, h5py.File):
        with open_results(f) as fh:
            return scenario_of_row(camp, fh, row)
    g = int(f["scenarios"]["grid_index"][row])
    s = grid_scenario(camp, g)
    for k in estimated_keys(camp):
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
        for m in (*METRICS, *(p for p in PLANNED if p in sc), "wall_s"):
            cols[m] = sc[m][...]
        st = sc["station"][...]
        for i in range(3):
            cols[f"station[{i}]"] = st[:, i]
        for name, (bit, _) in planner.FAILURE_MODES.items():
            cols[name] = (cols["failures"] & bit) != 0
        gi = cols["grid_index"]
        for k, v in grid_values(f).items():
            cols[f"sweep.{k}"] = v[gi]
        for grp in ("params", "estimate"):
            if grp not in sc:
                continue

            def visit(name, obj, grp=grp):
                if isinstance(obj, h5py.Dataset):
                    v = obj[...]
                    if v.ndim == 1:
                        cols[f"{grp}.{name}"] = v
                    else:
                        flat = v.reshape(len(v), -1)
                        for i in range(flat.shape[1]):
                            idx = np.unravel_index(i, v.shape[1:])
                            cols[f"{grp}.{name}[{','.join(map(str, idx))}]"] = flat[:, i]

            sc[grp].visititems(visit)
        df = pd.DataFrame(cols)
        df.attrs["config"] = f.attrs["config"]
        keys = _summary_keys(f)
        first = ["n_done", "n_success", "success_rate", "success_ci_low", "success_ci_high"]
        first += ["serious_rate", "minor_rate"]
        order = [k for k in first if k in keys] + [k for k in keys if k not in first]
        summ = pd.DataFrame({k: f["summary"][k][...] for k in order})
        for k, v in grid_values(f).items():
            summ.insert(0, k, v)
        df.attrs["summary"] = summ
    return df


def _summary_keys(f):
    keys = []
    f["summary"].visititems(lambda n, o: keys.append(n) if isinstance(o, h5py.Dataset) else None)
    return keys
