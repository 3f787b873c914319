"""Scenario files: YAML → ``Scenario``, with one clear message per error.

Every key has a built-in default (``scenario.py``), so an empty file is the
default scenario. Rejected before anything runs, each with the dotted key and
the value, in one line: unknown keys (with a "did you mean"), wrong types,
wrong shapes, numbers that are not finite or beyond ``_numbers``' bounds,
counts beyond ``LIMITS``, and non-physical values.
"""

from __future__ import annotations

import dataclasses
import difflib
import reprlib
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from ._numbers import MIN_POSITIVE, NotANumber, as_array, as_float
from .guidance import whole_multiple
from .scenario import ARM_JOINT_KEYS, ARM_PRESETS, ArmConfig, Scenario, custom_arm, get_value

DEFAULT_ARM = ArmConfig().preset  # the arm of a file that gives neither arm.preset nor arm.dh

__all__ = [
    "ConfigError",
    "LIMITS",
    "MAX_STEPS",
    "horizon_steps",
    "load_scenario",
    "read_yaml",
    "scenario_from_dict",
    "validate_scenario",
]

# Upper bounds on the counts that size the compiled program (SPEC §4): far
# above any useful study, far below where a batch exhausts memory. Sizes from
# XLA's memory analysis of the compiled default planner (batch 4, N_S 8 to
# 4096, t_max 1500 to 15000 s): about 300-500 B per guidance step and 500 B
# per NOISBPP sample, per scenario of a batch. In use (campaigns/,
# benchmarks/, the thesis): N_S 16-1024, N_int 4-100, 60 IK iterations, 64
# gain nodes, 7 joints, 2225 steps.
LIMITS = {
    # key: (bound, why)
    "planner.n_samples": (65536, "memory: about 500 B per sample per scenario of a batch"),
    "planner.n_int": (1000, "each interval is a sequential NOISBPP step of 2 N_S samples"),
    "planner.ik_iters": (10000, "a fixed-count loop run for every scenario"),
    "guidance.gain_nodes": (4096, "the gain table's relative error is < 3e-7 at 64 nodes"),
    "arm.dh": (64, "joints: every sample holds the arm's frames and Jacobian"),
}
# Guidance steps over the planner's horizon (``horizon_steps``): the whole
# trajectory is kept, about 500 B per step per scenario of a batch, so 0.5 GB
# per scenario at the bound.
MAX_STEPS = 1_000_000

# Messages stay short and on one line whatever the value: long values are
# abbreviated, non-printable characters (a newline in a key) escaped.
_repr = reprlib.Repr()  # keyword arguments only from Python 3.12
_repr.maxlevel, _repr.maxstring, _repr.maxother, _repr.maxlong = 3, 80, 80, 40


def _show(value, width: int = 200) -> str:
    try:
        r = repr(value)
        if len(r) > width:
            r = _repr.repr(value)
    except (ValueError, RecursionError):  # an int past Python's str limit, or nested too deep
        return f"<{type(value).__name__}>"
    return r if len(r) <= width else r[: width - 3] + "..."


def _one_line(text: str) -> str:
    return "".join(c if c.isprintable() else repr(c)[1:-1] for c in text)


class ConfigError(ValueError):
    """A bad configuration: ``str(e)``, one line, names the dotted key and the value."""

    def __init__(self, key: str, value: Any, why: str):
        self.key, self.value, self.why = key, value, why
        super().__init__(_one_line(f"{key} = {_show(value)}: {why}"))


def _convert(key: str, value: Any, default: Any) -> Any:
    if dataclasses.is_dataclass(default):
        if value is None:
            return default
        if not isinstance(value, dict):
            raise ConfigError(key, value, "expected a mapping of keys")
        return _section(key, value, default)
    if isinstance(default, bool):
        if not isinstance(value, bool):
            raise ConfigError(key, value, "expected true or false")
        return value
    if isinstance(default, int):
        if not (isinstance(value, int) and not isinstance(value, bool)):
            raise ConfigError(key, value, "expected an integer")
        return value
    if isinstance(default, str):
        if not isinstance(value, str):
            raise ConfigError(key, value, "expected a string")
        return value
    try:
        if isinstance(default, float):
            return as_float(value)
        if isinstance(default, tuple):
            return _totuple(as_array(value, np.asarray(default).ndim))
    except NotANumber as e:
        raise ConfigError(key, value, str(e)) from None
    raise ConfigError(key, value, "unsupported key type")  # pragma: no cover


def _totuple(arr):
    return tuple(_totuple(a) for a in arr) if arr.ndim > 1 else tuple(float(a) for a in arr)


def _section(prefix: str, data: dict, default):
    if isinstance(default, ArmConfig):
        return _arm_section(prefix, data)
    return _fields(prefix, data, default)


def _arm_section(prefix: str, data: dict) -> ArmConfig:
    """The ``arm`` section: a named arm (``arm.preset``) with the file's keys
    over it, or an arm of your own (``preset: none``, the default when the
    file gives an ``arm.dh`` of another length than the default arm's) whose
    per-joint keys default for any N (``scenario.custom_arm``)."""
    pkey = f"{prefix}.preset" if prefix else "preset"
    name = data.get("preset", DEFAULT_ARM)
    if "preset" not in data and "dh" in data:
        # A DH table of the default arm's length keeps its per-joint values
        # (the files written before presets mean that arm); one of another
        # length is an arm of your own.
        dh = _convert(f"{prefix}.dh", data["dh"], ARM_PRESETS[DEFAULT_ARM].dh)
        name = DEFAULT_ARM if len(dh) == len(ARM_PRESETS[DEFAULT_ARM].dh) else "none"
    known = [*ARM_PRESETS, "none"]
    if not isinstance(name, str) or name not in known:
        close = difflib.get_close_matches(str(name), known, n=1)
        hint = f"; did you mean '{close[0]}'?" if close else ""
        raise ConfigError(pkey, name, f"unknown arm; known: {', '.join(known)}{hint}")
    if name != "none":
        arm = _fields(prefix, data, ARM_PRESETS[name])
        n = len(arm.dh)
        for k in ARM_JOINT_KEYS:  # a preset's own per-joint values under a DH table of another length
            if k not in data and len(getattr(arm, k)) != n:
                raise ConfigError(
                    f"{prefix}.{k}",
                    getattr(arm, k),
                    f"the preset '{name}' has {len(getattr(arm, k))} values, but {prefix}.dh has {n} rows: "
                    f"give {prefix}.{k} for this arm, or leave out {prefix}.preset",
                )
        return arm
    if "dh" not in data:
        raise ConfigError(f"{prefix}.dh", None, "required for an arm of your own (arm.preset: none)")
    given = _fields(prefix, data, ArmConfig())  # converts and checks the names of the keys given
    return custom_arm(given.dh, {k: getattr(given, k) for k in data})


def _fields(prefix: str, data: dict, default):
    names = [f.name for f in dataclasses.fields(default)]
    changes = {}
    for k, v in data.items():
        key = f"{prefix}.{k}" if prefix else str(k)
        if k not in names:
            close = difflib.get_close_matches(str(k), names, n=1)
            hint = f"; did you mean '{close[0]}'?" if close else f"; known keys: {', '.join(names)}"
            raise ConfigError(key, v, "unknown key" + hint)
        changes[k] = _convert(key, v, getattr(default, k))
    return dataclasses.replace(default, **changes)


def scenario_from_dict(data: dict | None, prefix: str = "") -> Scenario:
    """Build and validate a ``Scenario`` from a mapping of sections."""
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise ConfigError(prefix or "(file)", data, "expected a mapping of sections")
    s = _section(prefix, data, Scenario())
    validate_scenario(s, prefix)
    return s


def _nested_list(a):
    return np.asarray(a).tolist()


def _k(prefix, key):
    return f"{prefix}.{key}" if prefix else key


def validate_scenario(s: Scenario, prefix: str = "") -> None:
    """Reject non-physical or inconsistent values (raises ``ConfigError``)."""

    def positive(key, v, why="must be > 0"):
        """``v`` (a number or a list of them) > 0, and not below MIN_POSITIVE:
        the models divide by it."""
        if not min(np.atleast_1d(v)) > 0:
            raise ConfigError(_k(prefix, key), v, why)
        if not min(np.atleast_1d(v)) >= MIN_POSITIVE:
            raise ConfigError(_k(prefix, key), v, f"must be >= {MIN_POSITIVE:.0e} (the models divide by it)")

    def inertia_matrix(key, v, shape=(3, 3)):
        """An inertia tensor (or a stack of them): symmetric, positive
        definite, its principal moments within the triangle inequality
        (I_1 + I_2 >= I_3: a mass distribution has them)."""
        J = np.asarray(v, dtype=float)
        if J.shape != shape:
            want = "x".join(map(str, shape))
            raise ConfigError(_k(prefix, key), v, f"expected {want} values (a 3x3 matrix per body)")
        for i, Ji in enumerate(J.reshape(-1, 3, 3)):
            at = f"{key}[{i}]" if J.ndim == 3 else key
            if not np.allclose(Ji, Ji.T, rtol=1e-9, atol=1e-12 * np.abs(Ji).max()):
                raise ConfigError(_k(prefix, at), _nested_list(Ji), "must be symmetric")
            ev = np.linalg.eigvalsh(0.5 * (Ji + Ji.T))
            if ev.min() <= 0:
                raise ConfigError(_k(prefix, at), _nested_list(Ji), "must be positive definite")
            if ev[0] + ev[1] < ev[2] * (1 - 1e-9):
                raise ConfigError(
                    _k(prefix, at),
                    _nested_list(Ji),
                    f"principal moments {ev[0]:.4g}, {ev[1]:.4g}, {ev[2]:.4g} break the triangle "
                    "inequality (the two smaller must sum to at least the largest)",
                )

    def at_most(key, v, bound, why):
        if v > bound:
            raise ConfigError(_k(prefix, key), v, f"must be <= {bound} ({why})")

    positive("orbit.n", s.orbit.n)
    positive("chaser.mass", s.chaser.mass)
    positive("chaser.f_max", s.chaser.f_max)
    positive("chaser.half_size", s.chaser.half_size)
    inertia_matrix("chaser.inertia", s.chaser.inertia)
    positive("chaser.torque_max", s.chaser.torque_max)
    if not 0 < s.chaser.fov_deg < 180:
        raise ConfigError(_k(prefix, "chaser.fov_deg"), s.chaser.fov_deg, "must be in (0, 180)")
    for key in ("r0", "v0"):
        if len(getattr(s.chaser, key)) != 3:
            raise ConfigError(_k(prefix, f"chaser.{key}"), getattr(s.chaser, key), "expected 3 components")
    t = s.target
    J = np.asarray(t.inertia)
    if J.shape != (3, 3):
        raise ConfigError(_k(prefix, "target.inertia"), t.inertia, "expected a 3x3 matrix")
    if not np.allclose(J, J.T) or np.linalg.eigvalsh(0.5 * (J + J.T)).min() <= 0:
        raise ConfigError(_k(prefix, "target.inertia"), t.inertia, "must be symmetric positive definite")
    if len(t.q0) != 4 or np.linalg.norm(t.q0) < 1e-9:
        raise ConfigError(_k(prefix, "target.q0"), t.q0, "expected a non-zero quaternion of 4 components")
    for key, n in (("omega0", 3), ("keep_out", 3), ("grasp_position", 3)):
        if len(getattr(t, key)) != n:
            raise ConfigError(_k(prefix, f"target.{key}"), getattr(t, key), f"expected {n} components")
    positive("target.keep_out", t.keep_out, "semi-axes must be > 0")
    positive("target.radius", t.radius)
    positive("target.body_radius", t.body_radius)
    Rg = np.asarray(t.grasp_rotation)
    if Rg.shape != (3, 3) or not np.allclose(Rg.T @ Rg, np.eye(3), atol=1e-6) or np.linalg.det(Rg) < 0:
        raise ConfigError(
            _k(prefix, "target.grasp_rotation"), t.grasp_rotation, "must be a 3x3 rotation matrix"
        )

    a = s.arm
    dh = np.asarray(a.dh)
    if dh.ndim != 2 or dh.shape[1] != 4:
        raise ConfigError(_k(prefix, "arm.dh"), a.dh, "expected rows of (d, a, alpha, theta_offset)")
    n = dh.shape[0]
    bound, why = LIMITS["arm.dh"]
    if n > bound:
        raise ConfigError(_k(prefix, "arm.dh"), a.dh, f"must have <= {bound} rows ({why})")
    for key in ARM_JOINT_KEYS:
        if len(getattr(a, key)) != n:
            raise ConfigError(
                _k(prefix, f"arm.{key}"),
                getattr(a, key),
                f"{len(getattr(a, key))} values, but arm.dh has {n} rows (one value per joint)",
            )
    for key in ("mount", "tool"):
        T = np.asarray(getattr(a, key))
        ok = T.shape == (4, 4) and np.allclose(T[3], [0, 0, 0, 1])
        ok = (
            ok and np.allclose(T[:3, :3].T @ T[:3, :3], np.eye(3), atol=1e-6) and np.linalg.det(T[:3, :3]) > 0
        )
        if not ok:
            raise ConfigError(
                _k(prefix, f"arm.{key}"), getattr(a, key), "must be a 4x4 homogeneous transform"
            )
    qmin, qmax = np.asarray(a.q_min), np.asarray(a.q_max)
    bad = np.nonzero(qmin >= qmax)[0]
    if bad.size:
        i = int(bad[0])
        raise ConfigError(
            _k(prefix, f"arm.q_min[{i}]"), float(qmin[i]), f"must be < arm.q_max[{i}] = {qmax[i]}"
        )
    q0 = np.asarray(a.q0)
    if np.any(q0 < qmin) or np.any(q0 > qmax):
        raise ConfigError(_k(prefix, "arm.q0"), a.q0, "must lie within [q_min, q_max]")
    for key in ("qd_max", "qdd_max"):
        positive(f"arm.{key}", getattr(a, key))
    if min(a.branch_margin) < 0:
        raise ConfigError(_k(prefix, "arm.branch_margin"), a.branch_margin, "must be >= 0")
    positive("arm.link_radius", a.link_radius)
    positive("arm.tau_max", a.tau_max)
    if s.chaser.mode not in ("free-flying", "free-floating"):
        raise ConfigError(_k(prefix, "chaser.mode"), s.chaser.mode, "must be free-flying or free-floating")
    jerk = np.asarray(a.qddd_max, float)
    if s.chaser.mode == "free-floating" and np.any(jerk > 0):
        raise ConfigError(
            _k(prefix, "chaser.mode"),
            s.chaser.mode,
            "free-floating takes no arm.qddd_max yet (the base's integration cuts the bang-bang profiles)",
        )
    if np.any(jerk < 0) or (np.any(jerk > 0) and not np.all(jerk > 0)):
        raise ConfigError(
            _k(prefix, "arm.qddd_max"),
            a.qddd_max,
            "must be > 0 on every joint (a jerk limit) or 0 on every joint (none)",
        )
    if np.all(jerk > 0):
        tau = float(np.max(2.0 * np.asarray(a.qdd_max) / jerk))
        if tau >= s.planner.dt_int:
            raise ConfigError(
                _k(prefix, "arm.qddd_max"),
                a.qddd_max,
                f"the jerk window max(2 qdd_max / qddd_max) = {tau:.4g} s must be < planner.dt_int = "
                f"{s.planner.dt_int} s",
            )
    positive("arm.link_mass", a.link_mass, "every link's mass must be > 0")
    if np.asarray(a.link_com).shape != (n, 3):
        raise ConfigError(_k(prefix, "arm.link_com"), a.link_com, "expected one (x, y, z) row per joint")
    inertia_matrix("arm.link_inertia", a.link_inertia, (n, 3, 3))

    g = s.guidance
    for key in ("dt", "dt_lqr", "k_h", "d_min", "tol_r", "tol_v", "t_max"):
        positive(f"guidance.{key}", getattr(g, key))
    if g.k_p < 0:
        raise ConfigError(_k(prefix, "guidance.k_p"), g.k_p, "must be >= 0")
    if whole_multiple(g.dt_lqr, g.dt) is None:
        raise ConfigError(
            _k(prefix, "guidance.dt_lqr"), g.dt_lqr, f"must be a whole multiple of guidance.dt = {g.dt}"
        )
    if g.gain_nodes != 0 and g.gain_nodes < 2:
        raise ConfigError(_k(prefix, "guidance.gain_nodes"), g.gain_nodes, "must be 0 (no table) or >= 2")
    at_most("guidance.gain_nodes", g.gain_nodes, *LIMITS["guidance.gain_nodes"])
    st = np.asarray(g.station)
    if st.shape != (3,) or np.linalg.norm(st) == 0:
        raise ConfigError(_k(prefix, "guidance.station"), g.station, "expected 3 components, not the origin")
    h = float(np.sum((st / np.asarray(t.keep_out)) ** 2) - 1)
    if h <= 0:
        raise ConfigError(_k(prefix, "guidance.station"), g.station, "lies inside the keep-out zone")

    p = s.planner
    if p.n_samples < 1:
        raise ConfigError(_k(prefix, "planner.n_samples"), p.n_samples, "must be >= 1")
    at_most("planner.n_samples", p.n_samples, *LIMITS["planner.n_samples"])
    if not 0.0 < p.limit_margin <= 1.0:
        raise ConfigError(_k(prefix, "planner.limit_margin"), p.limit_margin, "must be in (0, 1]")
    if p.n_int < 2:
        raise ConfigError(_k(prefix, "planner.n_int"), p.n_int, "must be >= 2")
    at_most("planner.n_int", p.n_int, *LIMITS["planner.n_int"])
    if p.ik_iters < 1:
        raise ConfigError(_k(prefix, "planner.ik_iters"), p.ik_iters, "must be >= 1")
    at_most("planner.ik_iters", p.ik_iters, *LIMITS["planner.ik_iters"])
    positive("planner.dt_int", p.dt_int)
    if whole_multiple(p.dt_int, g.dt) is None:
        raise ConfigError(
            _k(prefix, "planner.dt_int"), p.dt_int, f"must be a whole multiple of guidance.dt = {g.dt}"
        )
    if g.station_mode not in ("facing", "fixed"):
        raise ConfigError(_k(prefix, "guidance.station_mode"), g.station_mode, "must be 'facing' or 'fixed'")
    if p.sampling not in ("guided", "uniform"):
        raise ConfigError(_k(prefix, "planner.sampling"), p.sampling, "must be 'guided' or 'uniform'")
    if p.cloud_precision not in ("float64", "float32"):
        raise ConfigError(
            _k(prefix, "planner.cloud_precision"), p.cloud_precision, "must be 'float64' or 'float32'"
        )
    if p.ik_damping < 0:
        raise ConfigError(_k(prefix, "planner.ik_damping"), p.ik_damping, "must be >= 0")
    if p.ik_damping == 0 and n < 6:  # J W⁻¹Jᵀ (6x6) has rank N < 6 everywhere: the DLS needs λ > 0
        raise ConfigError(
            _k(prefix, "planner.ik_damping"), p.ik_damping, f"must be > 0 for an arm of {n} < 6 joints"
        )
    c = s.capture
    for key in ("tol_position", "tol_attitude_deg", "tol_velocity", "tol_rate_deg_s"):
        positive(f"capture.{key}", getattr(c, key))
    if len(c.window) != 2 or not 0 <= c.window[0] <= c.window[1]:
        raise ConfigError(
            _k(prefix, "capture.window"), c.window, "expected [start, end] with 0 <= start <= end"
        )
    _check_horizon(s, prefix)

    # Reach: the station must bring the grasp point's sphere within the arm's reach.
    reach = float(np.sum(np.hypot(dh[:, 0], dh[:, 1]))) + float(np.linalg.norm(np.asarray(a.tool)[:3, 3]))
    mount = float(np.linalg.norm(np.asarray(a.mount)[:3, 3]))
    closest = float(np.linalg.norm(st)) - mount - float(np.linalg.norm(t.grasp_position))
    if closest > reach:
        raise ConfigError(
            _k(prefix, "guidance.station"),
            g.station,
            f"the grasp point never comes within the arm's reach "
            f"({reach:.2f} m; it stays {closest:.2f} m away)",
        )


def _horizon_parts(s: Scenario) -> dict:
    """The parts of the planner's horizon (``scenario.plan_static``), s."""
    g, p, c = s.guidance, s.planner, s.capture
    return {
        "guidance.t_max": g.t_max,
        "planner.dt_int": p.n_int * p.dt_int,
        "capture.window": c.window[1],
        "guidance.dt_lqr": g.dt_lqr,
    }


def horizon_steps(s: Scenario) -> float:
    """Guidance steps of the planner's horizon, (t_max + n_int·dt_int +
    window[1] + dt_lqr) / dt: the length of every trajectory it keeps."""
    return sum(_horizon_parts(s).values()) / s.guidance.dt


def _check_horizon(s: Scenario, prefix: str) -> None:
    """At most MAX_STEPS steps; the message blames the longest part of the horizon."""
    parts, g = _horizon_parts(s), s.guidance
    horizon = sum(parts.values())
    steps = horizon / g.dt
    if steps > MAX_STEPS:
        key = max(parts, key=parts.get)
        raise ConfigError(
            _k(prefix, key),
            get_value(s, key),
            f"the planner's horizon t_max + n_int*dt_int + window[1] + dt_lqr = {horizon:.6g} s is "
            f"{steps:.3g} steps of guidance.dt = {g.dt:g} s; must be <= {MAX_STEPS} steps (memory: the "
            "trajectory is kept at every step, about 500 B per step per scenario of a batch)",
        )


def read_yaml(path: str | Path):
    """``yaml.safe_load`` of a file; unreadable or invalid files raise ``ConfigError``."""
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as e:
        raise ConfigError(str(path), None, f"cannot read the file ({e.strerror})") from None
    except UnicodeDecodeError:
        raise ConfigError(str(path), None, "not a text (YAML) file") from None
    try:
        return yaml.safe_load(text)
    except yaml.YAMLError as e:
        mark = getattr(e, "problem_mark", None)
        where = f" at line {mark.line + 1}" if mark else ""
        raise ConfigError(str(path), None, f"not valid YAML{where}") from None
    except ValueError:  # an integer of more digits than Python converts (sys.get_int_max_str_digits)
        raise ConfigError(str(path), None, "holds a number too long to read") from None
    except RecursionError:
        raise ConfigError(str(path), None, "nested too deeply") from None


def load_scenario(path: str | Path) -> Scenario:
    """Read a scenario file (YAML). An empty file is the default scenario."""
    data = read_yaml(path)
    if data is not None and not isinstance(data, dict):
        raise ConfigError(str(path), data, "expected a mapping of sections")
    return scenario_from_dict(data)
