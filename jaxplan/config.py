"""Scenario files: YAML → ``Scenario``, with one clear message per error.

Every key has a built-in default (``scenario.py``), so an empty file is the
default scenario. Rejected before anything runs, each with the dotted key and
the value: unknown keys (with a "did you mean"), wrong types, wrong shapes
and non-physical values.
"""

from __future__ import annotations

import dataclasses
import difflib
import math
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from .guidance import whole_multiple
from .scenario import Scenario

__all__ = ["ConfigError", "load_scenario", "read_yaml", "scenario_from_dict", "validate_scenario"]


class ConfigError(ValueError):
    """A bad configuration: ``str(e)`` names the dotted key and the value."""

    def __init__(self, key: str, value: Any, why: str):
        self.key, self.value, self.why = key, value, why
        super().__init__(f"{key} = {value!r}: {why}")


def _is_number(x) -> bool:
    return isinstance(x, int | float) and not isinstance(x, bool)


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
    if isinstance(default, float):
        if not _is_number(value):
            raise ConfigError(key, value, "expected a number")
        if not math.isfinite(value):
            raise ConfigError(key, value, "must be finite")
        return float(value)
    if isinstance(default, str):
        if not isinstance(value, str):
            raise ConfigError(key, value, "expected a string")
        return value
    if isinstance(default, tuple):
        ndim = np.asarray(default).ndim
        try:
            arr = np.asarray(value, dtype=float)
        except (TypeError, ValueError):
            raise ConfigError(key, value, f"expected a {ndim}-d list of numbers") from None
        if arr.ndim != ndim or arr.size == 0 or isinstance(value, str | bool):
            raise ConfigError(key, value, f"expected a {ndim}-d list of numbers")
        if not np.all(np.isfinite(arr)):
            raise ConfigError(key, value, "must be finite")
        return _totuple(arr)
    raise ConfigError(key, value, "unsupported key type")  # pragma: no cover


def _totuple(arr):
    return tuple(_totuple(a) for a in arr) if arr.ndim > 1 else tuple(float(a) for a in arr)


def _section(prefix: str, data: dict, default):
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
    s = _section(prefix, data or {}, Scenario())
    validate_scenario(s, prefix)
    return s


def _k(prefix, key):
    return f"{prefix}.{key}" if prefix else key


def validate_scenario(s: Scenario, prefix: str = "") -> None:
    """Reject non-physical or inconsistent values (raises ``ConfigError``)."""

    def positive(key, v):
        if not v > 0:
            raise ConfigError(_k(prefix, key), v, "must be > 0")

    positive("orbit.n", s.orbit.n)
    positive("chaser.mass", s.chaser.mass)
    positive("chaser.f_max", s.chaser.f_max)
    positive("chaser.half_size", s.chaser.half_size)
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
    if min(t.keep_out) <= 0:
        raise ConfigError(_k(prefix, "target.keep_out"), t.keep_out, "semi-axes must be > 0")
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
    for key in ("q0", "q_min", "q_max", "qd_max", "qdd_max", "branch_margin"):
        if len(getattr(a, key)) != n:
            raise ConfigError(
                _k(prefix, f"arm.{key}"), getattr(a, key), f"expected {n} values, one per DH row"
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
        if min(getattr(a, key)) <= 0:
            raise ConfigError(_k(prefix, f"arm.{key}"), getattr(a, key), "must be > 0")
    if min(a.branch_margin) < 0:
        raise ConfigError(_k(prefix, "arm.branch_margin"), a.branch_margin, "must be >= 0")
    positive("arm.link_radius", a.link_radius)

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
    st = np.asarray(g.station)
    if st.shape != (3,) or np.linalg.norm(st) == 0:
        raise ConfigError(_k(prefix, "guidance.station"), g.station, "expected 3 components, not the origin")
    h = float(np.sum((st / np.asarray(t.keep_out)) ** 2) - 1)
    if h <= 0:
        raise ConfigError(_k(prefix, "guidance.station"), g.station, "lies inside the keep-out zone")

    p = s.planner
    if p.n_samples < 1:
        raise ConfigError(_k(prefix, "planner.n_samples"), p.n_samples, "must be >= 1")
    if not 0.0 < p.limit_margin <= 1.0:
        raise ConfigError(_k(prefix, "planner.limit_margin"), p.limit_margin, "must be in (0, 1]")
    if p.n_int < 2:
        raise ConfigError(_k(prefix, "planner.n_int"), p.n_int, "must be >= 2")
    if p.ik_iters < 1:
        raise ConfigError(_k(prefix, "planner.ik_iters"), p.ik_iters, "must be >= 1")
    positive("planner.dt_int", p.dt_int)
    if whole_multiple(p.dt_int, g.dt) is None:
        raise ConfigError(
            _k(prefix, "planner.dt_int"), p.dt_int, f"must be a whole multiple of guidance.dt = {g.dt}"
        )
    if g.station_mode not in ("facing", "fixed"):
        raise ConfigError(_k(prefix, "guidance.station_mode"), g.station_mode, "must be 'facing' or 'fixed'")
    if p.sampling not in ("guided", "uniform"):
        raise ConfigError(_k(prefix, "planner.sampling"), p.sampling, "must be 'guided' or 'uniform'")
    if p.ik_damping < 0:
        raise ConfigError(_k(prefix, "planner.ik_damping"), p.ik_damping, "must be >= 0")
    c = s.capture
    for key in ("tol_position", "tol_attitude_deg", "tol_velocity", "tol_rate_deg_s"):
        positive(f"capture.{key}", getattr(c, key))
    if len(c.window) != 2 or not 0 <= c.window[0] <= c.window[1]:
        raise ConfigError(
            _k(prefix, "capture.window"), c.window, "expected [start, end] with 0 <= start <= end"
        )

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


def load_scenario(path: str | Path) -> Scenario:
    """Read a scenario file (YAML). An empty file is the default scenario."""
    data = read_yaml(path)
    if data is not None and not isinstance(data, dict):
        raise ConfigError(str(path), data, "expected a mapping of sections")
    return scenario_from_dict(data)
