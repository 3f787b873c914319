"""The compiled campaign program: scenarios of one grid point, planned in
fixed-width batches.

Owns the pure function ``run_scenarios(camp, g, ids)``, the one compiled
program per grid point's static structure behind it (``_program``), its
``jax.export`` cache next to the persistent XLA cache, the split of the
scenario axis over the local devices (one per-device program, run by each
device as an XLA replica: ``_on_devices``), and the count of seconds spent
compiling (``compile_seconds``, so that rates and ETAs can leave it out).

Scenario ``s`` of grid point ``g`` is drawn from the key
``fold_in(fold_in(key(seed), g), s)`` (``jaxplan.dispersions``); its drawn
values replace the base scenario's numbers inside the same compiled program
that plans it, so the values stored under ``params/`` are by construction the
ones the planner used. Scenarios run in batches of exactly ``camp.batch`` per
device (the last one padded by repeating an id): the bits do not depend on
the chunking, an interruption or the worker.
"""

from __future__ import annotations

import contextlib
import hashlib
import os
import threading
import time
import warnings
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from . import dispersions as disp
from . import knowledge as know
from . import planner
from .campaign import Campaign, GridPoint
from .scenario import plan_params, plan_static, scenario_values

__all__ = ["run_scenarios", "compile_seconds"]

# ----------------------------------------------------------- compile time
#
# Seconds this process has spent lowering and compiling (or loading from the
# cache) JAX programs, from jax.monitoring's duration events. The
# driver subtracts the part spent inside a chunk from its wall time, so that
# the rate, the ETA and the stored ``wall_s`` are compute time only.

# The tracing event is left out: it nests (an inner jit is traced inside the
# outer one, and each reports), so its durations would count twice. The
# tracing of the planner happens inside ``_program`` (``jax.export``), which
# is timed as a whole.
_COMPILE_EVENTS = (
    "/jax/core/compile/jaxpr_to_mlir_module_duration",
    "/jax/core/compile/backend_compile_duration",
)
_compile_s = [0.0]
_compile_lock = threading.Lock()


def _on_duration(event: str, secs: float, **_):
    if event in _COMPILE_EVENTS:
        with _compile_lock:
            _compile_s[0] += secs


jax.monitoring.register_event_duration_secs_listener(_on_duration)

_xla_cache_hits = threading.local()  # loads from JAX's persistent cache, per thread


def _on_event(event: str, **_):
    if event == "/jax/compilation_cache/cache_hits":
        _xla_cache_hits.n = getattr(_xla_cache_hits, "n", 0) + 1


jax.monitoring.register_event_listener(_on_event)


def compile_seconds() -> float:
    """Seconds spent compiling (tracing, lowering, XLA or a cache load) so far
    in this process."""
    with _compile_lock:
        return _compile_s[0]


# --------------------------------------------------------------- program

_COMPILED: dict = {}


PLANNED = {  # outcome column of a campaign with knowledge: -> field of ``planner.Planned``
    "planned_pos_error": "pos_error",
    "planned_att_error_deg": "att_error_deg",
    "planned_vel_error": "vel_error",
    "planned_rate_error_deg_s": "rate_error_deg_s",
    "replans": "replans",
    "replans_kept": "replans_kept",
}


def static_of(gp: GridPoint):
    """The planner's static structure at a grid point: the scenario's, and
    the re-plan period in waypoints."""
    s = gp.scenario
    L = round(gp.replan / s.planner.dt_int) if gp.replan is not None else 0
    # A period past the arm phase re-plans nothing (the estimate at t_start only).
    return plan_static(s)._replace(replan_steps=min(L, s.planner.n_int))


def shared_gain(static, camp: Campaign):
    """``static`` with the orbit's shared gain table on (``guidance.GuidanceGrid.shared_gain``)
    unless the campaign disperses ``orbit.n``: the table is then the same for every
    scenario of a batch, computed once per batch."""
    return static._replace(grid=static.grid._replace(shared_gain="orbit.n" not in camp.dispersions))


def program_values(gp: GridPoint) -> dict:
    """The traced numbers of a grid point's program: the scenario's
    (``scenario_values``) and the knowledge distributions' parameters."""
    v = scenario_values(gp.scenario)
    for name, d in gp.knowledge.items():
        v.update(know.param_values(name, d))
    return v


def scenario_params(camp: Campaign, gp: GridPoint, sid, g=0, base: dict | None = None):
    """``(PlanParams, planner key, values)`` of scenario ``sid`` of grid
    point ``g`` (``gp``, the campaign's grid point ``g``), drawn as the
    sweep's program draws it (``dispersions.scenario_draws``): for
    benchmarks and checks that rebuild one scenario. ``base``: the program
    values to draw on (default ``program_values(gp)``). jit- and vmap-able
    in ``sid``."""
    if base is None:
        base = {k: jnp.asarray(v) for k, v in program_values(gp).items()}
    v, _, k = disp.scenario_draws(camp.seed, dict(camp.dispersions), base, g, sid)
    return plan_params(gp.scenario, v), disp.planner_key(k), v


def _signature(camp: Campaign, gp: GridPoint) -> tuple:
    """What the compiled program of a grid point depends on besides traced numbers."""
    s = gp.scenario
    d = tuple(
        (k, v.dist, tuple(tuple(np.ravel(a).tolist()) for a in v.args)) for k, v in camp.dispersions.items()
    )
    g, pl, c = s.guidance, s.planner, s.capture
    kn = tuple((k, v.dist) for k, v in gp.knowledge.items())  # its parameters are traced
    return (
        static_of(gp),
        *((kn,) if kn else ()),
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


def _knowing(gp: GridPoint, static, base, v, p, k):
    """The chaser's ``Knowledge`` of one scenario (``jaxplan.knowledge``):
    the first estimate and each re-plan's fresh errors, with the estimate
    of every estimated key."""
    est = {}
    fresh = {}
    n = planner.n_draws(static)
    for name, d in gp.knowledge.items():
        args = tuple(base[f"knowledge.{name}.{a}"] for a in know.parameters(d))
        e0 = know.error(name, d, args, know.knowledge_key(k, name, 0))
        est[name] = know.estimate(name, v[name], e0)
        if name in know.FRESH:
            fresh[name] = jax.vmap(
                lambda r, d=d, name=name, args=args: know.error(name, d, args, know.knowledge_key(k, name, r))
            )(jnp.arange(1, n + 1))
    zeros = jnp.zeros((n, 3), p.omega0.dtype)
    kn = planner.Knowledge(
        tq0=est["target.q0"] if "target.q0" in est else p.tq0,
        omega0=est.get("target.omega0", p.omega0),
        inertia=est.get("target.inertia", p.inertia),
        grasp_p=est.get("target.grasp_position", p.grasp_p),
        d_att=fresh.get("target.q0", zeros),
        d_rate=fresh.get("target.omega0", zeros),
    )
    return kn, est


def _program(camp: Campaign, gp: GridPoint):
    # The shapes and dtypes of the traced numbers too: a cached program takes only those.
    shapes = tuple((k, np.shape(v), str(np.asarray(v).dtype)) for k, v in sorted(program_values(gp).items()))
    sig = (_signature(camp, gp), shapes)
    fn = _COMPILED.get(sig)
    if fn is not None:
        return fn
    t0, c0 = time.perf_counter(), compile_seconds()  # exporting or loading one counts as compiling
    s = gp.scenario
    static = shared_gain(static_of(gp), camp)
    dispersions = dict(camp.dispersions)
    seed = camp.seed

    def one(base, g, sid):
        v, drawn, k = disp.scenario_draws(seed, dispersions, base, g, sid)
        p = plan_params(s, v)
        if not gp.knowledge:
            return planner.plan(p, disp.planner_key(k), static), drawn
        kn, est = _knowing(gp, static, base, v, p, k)
        o, pl = planner.plan_knowing(p, kn, disp.planner_key(k), static)
        keys = sorted(set(drawn) | set(est))
        drawn = {name: v[name] for name in keys}  # the truth of every dispersed or estimated key
        extra = {c: getattr(pl, f) for c, f in PLANNED.items()}
        extra.update({f"estimate/{name}": est.get(name, v[name]) for name in keys})
        return o, drawn, extra

    fn = jax.jit(jax.vmap(one, in_axes=(None, None, 0)))
    fn = _exported(fn, sig, gp, camp.batch)
    _COMPILED[sig] = fn
    with _compile_lock:  # what the duration events above did not already count
        _compile_s[0] += max(0.0, time.perf_counter() - t0 - (_compile_s[0] - c0))
    return fn


# ----------------------------------------------------------- program cache
#
# The persistent XLA cache saves the compilation but not the tracing and
# lowering before it (4-5 s of the planner program, issue 6). With the cache
# on, two more artefacts are kept next to the XLA entries, under
# ``jaxplan-programs/``:
#
# - ``<key>.jaxexe``: the compiled executable itself
#   (``jax.experimental.serialize_executable``). A warm process loads it and
#   calls it: no tracing, no lowering, no cache-key computation. Loading it
#   is then most of a warm start (issue 24: 1.6 s of the smoke program's
#   HLO module and buffer assignment rebuilt by XLA).
# - ``<key>.jaxexport``: the traced program (``jax.export``), the fallback
#   when the executable cannot be loaded: its compilation is then a hit of
#   the persistent XLA cache.
#
# Their keys cover everything each depends on: the signature, the input
# shapes, the package's source, jax, the platform and the device count;
# the executable's also jaxlib, ``XLA_FLAGS`` and the host (a compiled CPU
# executable carries machine code for this CPU's features). An executable
# that does not load (cut short or damaged on disk: its digest is checked
# first) is ignored and removed; the bits are the same either way. An
# executable that came from JAX's persistent cache is never saved (see
# ``_exported``; tests/test_cache.py). The digest guards against damage, not against
# tampering: the cache directory is trusted as JAX's own cache is.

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
    top = Path(__file__).parent
    for f in sorted(top.rglob("*.py")):  # the planner package's modules too
        h.update(str(f.relative_to(top)).encode())
        h.update(f.read_bytes())
    return h.hexdigest()


def _host() -> str:
    """What a compiled executable's machine code assumes of this host: the
    CPU's model and feature lines of ``/proc/cpuinfo`` (x86's ``model
    name`` and ``flags``, Arm's ``CPU implementer``/``part``/``variant``
    and ``Features``), the machine name, and the devices' kind and
    platform version (an accelerator's too)."""
    import platform

    keys = ("model name", "flags", "CPU implementer", "CPU part", "CPU variant", "Features")
    try:
        with open("/proc/cpuinfo") as f:
            lines = sorted({ln.strip() for ln in f if ln.startswith(keys)})
    except OSError:
        lines = [platform.processor()]
    d = jax.devices()[0]
    return repr((platform.machine(), lines, d.device_kind, d.client.platform_version))


def _xla_settings() -> tuple:
    """The settings besides the program that change what XLA compiles:
    ``XLA_FLAGS`` and the jax options that reach the lowering."""
    names = ("jax_enable_x64", "jax_default_matmul_precision", "jax_threefry_partitionable")
    return (os.environ.get("XLA_FLAGS", ""), *(getattr(jax.config, n, None) for n in names))


_EXE_MAGIC = b"jaxplan-exe-1\n"


def _write_atomic(path: Path, data: bytes) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f"{path.name}.{os.getpid()}.tmp")
    tmp.write_bytes(data)
    os.replace(tmp, path)


def _save_executable(path: Path, compiled) -> None:
    """``compiled`` (a ``jax.stages.Compiled``) written as
    magic + sha256 + zlib(pickle((executable, in_tree, out_tree)))."""
    import pickle
    import zlib

    from jax.experimental import serialize_executable

    body = zlib.compress(pickle.dumps(serialize_executable.serialize(compiled), protocol=5), 1)
    _write_atomic(path, _EXE_MAGIC + hashlib.sha256(body).digest() + body)


def _load_executable(path: Path):
    """The ``jax.stages.Compiled`` saved at ``path``, or None if there is
    none or it is damaged (checked by its digest before anything is
    unpickled or handed to XLA)."""
    import pickle
    import zlib

    from jax.experimental import serialize_executable

    try:
        raw = path.read_bytes()
    except OSError:
        return None
    n = len(_EXE_MAGIC)
    if not raw.startswith(_EXE_MAGIC) or hashlib.sha256(raw[n + 32 :]).digest() != raw[n : n + 32]:
        return None
    try:
        blob, in_tree, out_tree = pickle.loads(zlib.decompress(raw[n + 32 :]))
        return serialize_executable.deserialize_and_load(blob, in_tree, out_tree)
    except Exception:  # XLA refused it: compile again
        return None


def _exported(fn, sig, gp: GridPoint, batch: int):
    """``fn`` (one device's program: ``batch`` scenarios), run on every
    local device (``_on_devices``), or its compiled (or exported) form from
    (or saved to) the program cache."""
    d = jax.config.jax_compilation_cache_dir
    if not d or not _lapack_ready():
        return _on_devices(fn)
    import jaxlib

    spec = (
        {k: jax.ShapeDtypeStruct(jnp.shape(v), jnp.asarray(v).dtype) for k, v in program_values(gp).items()},
        jax.ShapeDtypeStruct((), jnp.int32),
        jax.ShapeDtypeStruct((batch,), jnp.int32),
    )
    nd = _devices()
    spec_all = spec if nd == 1 else (*spec[:2], jax.ShapeDtypeStruct((nd, batch), jnp.int32))
    # The traced program depends on the signature (its input shapes and batch
    # included), the package and jax; its executable also on jaxlib, XLA's
    # settings and the host it was compiled for.
    traced = (sig, _source_hash(), jax.__version__, jax.default_backend(), jax.local_device_count())
    key_export = _digest((traced, jax.config.jax_enable_x64))
    key_exe = _digest((traced, jaxlib.__version__, _xla_settings(), _host()))
    top = Path(d) / "jaxplan-programs"
    exe = _load_executable(top / f"{key_exe}.jaxexe")
    if exe is not None:
        return exe
    path = top / f"{key_export}.jaxexport"
    try:
        if path.exists():
            call = jax.export.deserialize(bytearray(path.read_bytes())).call
        else:
            exp = jax.export.export(fn)(*spec)
            _write_atomic(path, exp.serialize())
            call = exp.call
    except Exception:  # a damaged entry, no flatbuffers, an unexportable program: trace as usual
        return _on_devices(fn)
    hits = getattr(_xla_cache_hits, "n", 0)
    try:
        with _replicas():
            compiled = (jax.jit(call) if nd == 1 else _on_devices(call)).lower(*spec_all).compile()
    except Exception:
        return _on_devices(call)
    if getattr(_xla_cache_hits, "n", 0) != hits:
        # XLA's executable came from JAX's persistent cache. jaxlib 0.9
        # serialises such an executable without its machine code: saved, it
        # would load and then fail at its first call ("Function ... not
        # found"). So it is not saved (a damaged file is removed), and later
        # runs load it from XLA's cache again: a source change that leaves
        # the program as it was, or a damaged executable, costs that load.
        (top / f"{key_exe}.jaxexe").unlink(missing_ok=True)
        return compiled
    try:
        _save_executable(top / f"{key_exe}.jaxexe", compiled)
    except Exception:  # a full disk, an executable that cannot be serialised: run it unsaved
        pass
    return compiled


def _digest(x) -> str:
    return hashlib.sha256(repr(x).encode()).hexdigest()[:32]


def _devices() -> int:
    """Local devices the scenario axis is split over (``use_all_cores``)."""
    return jax.local_device_count()


@contextlib.contextmanager
def _replicas():
    """The context in which ``jax.pmap`` compiles one XLA program that every
    device runs as a replica of its own (``jax_pmap_shmap_merge`` off; on,
    as by default in jax 0.9, pmap is a sharded ``jit`` that XLA partitions
    for the devices: the same bits, a longer compilation). jax 0.9 warns
    that the option goes in 0.10 (pyproject pins < 0.10); without it, the
    default is used."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        try:
            from jax._src import config

            ctx = config.pmap_shmap_merge(False)
        except (ImportError, AttributeError, TypeError):
            ctx = contextlib.nullcontext()
        ctx.__enter__()
    try:
        yield
    finally:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", DeprecationWarning)
            ctx.__exit__(None, None, None)


def _on_devices(fn):
    """``fn`` (one device's program: ids (batch,) -> outputs (batch, ...))
    on every local device: ids (devices, batch) -> outputs (devices, batch,
    ...), device i planning row i. One device: ``fn`` itself.

    The devices run the same per-device program, compiled once as XLA
    replicas (``_replicas``): no SPMD partitioning of the whole program for
    the devices, which took 3.9 of the smoke program's 19.7 s of
    compilation on two devices (docs/scaling.md), and the bits of one
    device."""
    if _devices() == 1:
        return fn
    pf = jax.pmap(fn, in_axes=(None, None, 0))

    def on_devices(base, g, ids):
        with _replicas():  # traced and compiled as replicas at its first call
            return pf(base, g, ids)

    on_devices.lower = pf.lower  # under _replicas() (``_exported``)
    return on_devices


def run_scenarios(camp: Campaign, g: int, ids, values: dict | None = None) -> tuple[dict, dict]:
    """Plan scenarios ``ids`` (any number) of grid point ``g``.

    Returns ``(outcome, params)``: numpy arrays with a leading axis of
    ``len(ids)``: every ``Outcome`` field, and the drawn value of every
    dispersed key. Pure in (campaign, g, ids, values). With a
    ``knowledge:`` section, ``outcome`` also has the errors as planned and
    the re-plans (``PLANNED``) and ``estimate/<key>``, the first estimate
    of every dispersed or estimated key, and ``params`` the truth of each.

    ``values`` (dotted key -> number) replaces traced numbers of the grid
    point's scenario inside the same compiled program (``jaxplan.tune``
    evaluates candidate settings this way, without a compilation each).
    """
    ids = np.asarray(ids, dtype=np.int64)
    gp = camp.grid()[g]
    fn = _program(camp, gp)
    base = {k: jnp.asarray(v) for k, v in program_values(gp).items()}
    for k, v in (values or {}).items():
        if k not in base:
            raise KeyError(k)
        base[k] = jnp.asarray(v, base[k].dtype).reshape(base[k].shape)
    # One call plans `batch` scenarios per device: each device then runs the
    # same per-device program whatever their number, so the rows do not
    # depend on the machine (bit-identical to one device and to Dask workers).
    nd = _devices()
    W = camp.batch * nd
    outs, pars = [], []

    def rows(x, n):  # (devices, batch, ...) -> the first n of the W rows
        x = np.asarray(x)
        return (x if nd == 1 else x.reshape((W,) + x.shape[2:]))[:n]

    for i0 in range(0, len(ids), W):
        part = ids[i0 : i0 + W]
        pad = np.concatenate([part, np.full(W - len(part), part[-1], np.int64)]).astype(np.int32)
        o, d, *extra = fn(base, jnp.asarray(g, jnp.int32), pad if nd == 1 else pad.reshape(nd, camp.batch))
        n = len(part)
        outs.append({k: rows(x, n) for k, x in {**o._asdict(), **(extra[0] if extra else {})}.items()})
        pars.append({k: rows(x, n) for k, x in d.items()})
    cat = {k: np.concatenate([o[k] for o in outs]) for k in outs[0]}
    pcat = {k: np.concatenate([p[k] for p in pars]) for k in pars[0]} if pars and pars[0] else {}
    return cat, pcat
