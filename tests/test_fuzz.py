"""Property-based fuzzing of the configuration loaders (SPEC §4, issue 15).

Valid configurations (campaigns/smoke.yaml, tests/tiny_campaign.py's TINY, the
full default scenario) are mutated at random key paths, existing, misspelled
or new: a value replaced by anything YAML can hold (NaN, inf, 1e308, -0.0,
subnormals, integers past float64, bools, None, text, nested lists of any
shape, mappings with any keys), nudged (scaled, an element dropped or added),
deleted, or inserted. Every result either loads, and then every number of
every grid point's scenario is finite and within the bounds and the counts
are positive and bounded, or raises ``ConfigError`` whose message is one line
that starts with a real key path; a type error blames the path that was
mutated. No other exception, ever.

The loaders compile nothing (``scenario.plan_static`` is pure Python), so the
1,200 examples of a default run take a few seconds. Hypothesis runs
derandomized and without its example database: CI sees the same examples.
"""

import copy
import math
import re
from pathlib import Path

import numpy as np
import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from tiny_campaign import TINY

from jaxplan import cli
from jaxplan._numbers import MAX_MAGNITUDE
from jaxplan.campaign import (
    MAX_BATCH,
    MAX_GRID,
    MAX_ROWS,
    MAX_SEED,
    TOP_KEYS,
    campaign_from_dict,
    scenario_to_dict,
)
from jaxplan.config import LIMITS, MAX_STEPS, ConfigError, horizon_steps, scenario_from_dict
from jaxplan.dispersions import DISTRIBUTIONS
from jaxplan.knowledge import KNOWABLE
from jaxplan.scenario import Scenario, dispersible_keys, key_info, plan_static, scenario_values

ROOT = Path(__file__).resolve().parents[1]
SMOKE = yaml.safe_load((ROOT / "campaigns" / "smoke.yaml").read_text())
KNOWLEDGE = yaml.safe_load((ROOT / "campaigns" / "knowledge-rate.yaml").read_text())
SCENARIO = scenario_to_dict(Scenario())  # every key present
SCHEMA_KEYS = list(key_info(Scenario()))
DISPERSIBLE = dispersible_keys(Scenario())

FUZZ = settings(
    deadline=None,
    derandomize=True,
    database=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)


# ---------------------------------------------------------------- values

EXTREME_FLOATS = [1e308, -1e308, 5e-324, -5e-324, 2.2e-308, -0.0, 0.0, 1e12, 1.0000001e12, 1e-12, 9e-13]
EXTREME_FLOATS += [math.nan, math.inf, -math.inf, 2.0**53 + 2, 1e-300]
EXTREME_INTS = [10**400, -(10**400), 2**63, 2**63 - 1, 2**64, 2**31, 2**32, 65536, 65537, 1001, 0, 1, -1, 2]
NAMES = ["", "nan", "1.5", "facing", "fixed", "guided", "uniform", "float32", "float64", "rotation", "shell"]
NAMES += ["a\nb", "\x00", "é"]

scalars = st.one_of(
    st.floats(),  # NaN, ±inf, -0.0 and subnormals included
    st.sampled_from(EXTREME_FLOATS),
    st.floats(-200.0, 200.0),
    st.integers(),
    st.sampled_from(EXTREME_INTS),
    st.booleans(),
    st.none(),
    st.text(max_size=6),
    st.sampled_from(NAMES),
    st.dates(),  # what YAML also reads: !!timestamp, !!binary, !!set
    st.binary(max_size=3),
    st.sets(st.integers(0, 3), max_size=2),
)
dict_keys = st.one_of(
    st.text(max_size=6), st.integers(-3, 3), st.none(), st.booleans(), st.dates(), st.sampled_from(TOP_KEYS)
)
values = st.recursive(
    scalars,
    lambda kids: st.lists(kids, max_size=5) | st.dictionaries(dict_keys, kids, max_size=3),
    max_leaves=10,
)
# Lists of numbers close to the schema's shapes (3-, 4-, 7-vectors; 3x3, 4x4, 7x4).
near_shapes = st.builds(
    lambda rows, cols, x: [[x] * cols for _ in range(rows)] if rows else [x] * cols,
    st.sampled_from([0, 1, 2, 3, 4, 7]),
    st.sampled_from([0, 1, 2, 3, 4, 7]),
    st.one_of(st.floats(-10.0, 10.0), st.sampled_from(EXTREME_FLOATS)),
)
any_value = st.one_of(values, near_shapes)


def _misspell(k: str, how: int) -> str:
    if not k:
        return "x"
    return [k[:-1], k + "s", k[1:] + k[0], k.upper(), k.replace("_", ""), " " + k][how % 6]


@st.composite
def nudged(draw, v):
    """A value near ``v``: of its type and shape, mostly, but scaled or resized."""
    if isinstance(v, bool):
        return not v
    if isinstance(v, int | float):
        f = draw(st.sampled_from([-1.0, 0.0, 0.5, 2.0, 1e3, 1e6, 1e12, 1e-13, 1e300, math.nan]))
        try:
            out = v * f
            whole = int(out) if math.isfinite(out) else out
        except OverflowError:  # an int past float64
            out = whole = -v
        return draw(st.sampled_from([out, whole, v + 1, v - 1]))
    if isinstance(v, str):
        return _misspell(v, draw(st.integers(0, 5)))
    if isinstance(v, list) and v:
        i = draw(st.integers(0, len(v) - 1))
        how = draw(st.sampled_from(["drop", "dup", "nudge", "append"]))
        if how == "drop":
            return v[:i] + v[i + 1 :]
        if how == "dup":
            return v + [v[i]]
        if how == "nudge":
            return v[:i] + [draw(nudged(v[i]))] + v[i + 1 :]
        return v + [draw(any_value)]
    if isinstance(v, dict) and v:
        k = draw(st.sampled_from(list(v)))
        return {**v, k: draw(nudged(v[k]))}
    return draw(any_value)


# ---------------------------------------------------------------- mutations


class _Index(int):
    """A list index in a path (a plain int in a path is a mapping's key)."""


def _nodes(obj, path=()):
    """Every (path, value) of a nested mapping: mapping entries and list items."""
    yield path, obj
    if isinstance(obj, dict):
        for k, v in obj.items():
            yield from _nodes(v, (*path, k))
    elif isinstance(obj, list):
        for i, v in enumerate(obj):
            yield from _nodes(v, (*path, _Index(i)))


def _get(obj, path):
    for p in path:
        obj = obj[p]
    return obj


def _replace(data, path, value):
    """``data`` with the existing node at ``path`` replaced."""
    if not path:
        return value
    _get(data, path[:-1])[path[-1]] = value
    return data


def _put(data, path, value):
    """``data`` (a mapping) with mapping keys ``path`` set, creating mappings on
    the way (and replacing whatever else is there)."""
    obj = data
    for p in path[:-1]:
        if not isinstance(obj.get(p), dict):
            obj[p] = {}
        obj = obj[p]
    obj[path[-1]] = value
    return data


def _path_str(path) -> str:
    """A path as the loaders write it: ``scenario.arm.q0[2]``, ``dispersions.chaser.r0.dist``."""
    return "".join(f"[{p}]" if isinstance(p, _Index) else f".{p}" for p in path).lstrip(".")


dist_specs = st.one_of(
    st.builds(
        lambda d, args: {"dist": d, **args},
        st.sampled_from(list(DISTRIBUTIONS)),
        st.dictionaries(
            st.sampled_from(["low", "high", "mean", "std", "radius", "norm"]), any_value, max_size=3
        ),
    ),
    st.fixed_dictionaries({"dist": st.just("uniform"), "low": near_shapes, "high": near_shapes}),
    st.fixed_dictionaries({"dist": st.just("shell"), "radius": st.lists(scalars, max_size=3)}),
    st.fixed_dictionaries({"dist": any_value}),
    any_value,
)
knowledge_specs = st.one_of(
    dist_specs,
    st.fixed_dictionaries({"dist": st.just("small_rotation"), "std_deg": any_value}),
    st.builds(
        lambda d, args: {"dist": d, **args},
        st.sampled_from(["small_rotation", "normal", "uniform", "direction"]),
        st.dictionaries(st.sampled_from(["std_deg", "mean", "std", "low", "norm"]), any_value, max_size=3),
    ),
)
KNOWLEDGE_KEYS = list(KNOWABLE) + ["chaser.r0", "target.radius"]


@st.composite
def mutation(draw, data, campaign: bool):
    """One mutation of ``data``: returns (new data, the path it touched)."""
    data = copy.deepcopy(data)
    nodes = list(_nodes(data))
    kinds = ["replace", "nudge", "nudge", "nudge", "delete", "insert", "schema", "schema", "schema"] * 2 + [
        "root"
    ]
    kind = draw(st.sampled_from(kinds))
    if kind == "root":  # the whole file: any value, or empty
        return draw(st.one_of(st.none(), any_value)), ()
    if kind in ("replace", "nudge", "delete"):
        path, old = draw(st.sampled_from(nodes[1:] or nodes))
        if kind == "delete" and path:
            parent = _get(data, path[:-1])
            del parent[path[-1]]
            return data, path
        new = draw(nudged(old)) if kind == "nudge" else draw(any_value)
        return _replace(data, path, new), path
    if kind == "insert":
        if not isinstance(data, dict):
            data, nodes = {}, [((), {})]
        path, parent = draw(st.sampled_from([(p, v) for p, v in nodes if isinstance(v, dict)]))
        siblings = [k for k in parent if isinstance(k, str)]
        if siblings and draw(st.booleans()):
            key = _misspell(draw(st.sampled_from(siblings)), draw(st.integers(0, 5)))
        else:
            key = draw(dict_keys)
        parent[key] = draw(any_value)
        return data, (*path, key)
    # A key of the schema, present or not, set to any value (a spec under
    # dispersions, a list of values under sweep).
    key = draw(st.sampled_from(SCHEMA_KEYS))
    where = (
        draw(st.sampled_from(["scenario", "dispersions", "sweep", "knowledge", "replan"]))
        if campaign
        else "scenario"
    )
    if not isinstance(data, dict):
        data = {}
    if where == "knowledge":  # an entry of knowledge:, or a swept parameter of one
        name = draw(st.sampled_from(KNOWLEDGE_KEYS + [key]))
        if draw(st.booleans()):
            path = ("knowledge", name)
            return _put(data, path, draw(knowledge_specs)), path
        par = draw(st.sampled_from(["std", "std_deg", "mean", "low", "sd"]))
        path = ("sweep", f"knowledge.{name}.{par}")
        return _put(data, path, draw(st.lists(any_value, max_size=4))), path
    if where == "replan":
        if draw(st.booleans()):
            path = ("replan", draw(st.sampled_from(["every", "every", "evry"])))
            return _put(
                data, path, draw(st.one_of(any_value, st.sampled_from([5.0, 20, 0, -5, 2.5, 7, None])))
            ), path
        path = ("sweep", "replan.every")
        return _put(
            data, path, draw(st.lists(st.one_of(any_value, st.sampled_from([5.0, 3, None])), max_size=3))
        ), path
    if where == "dispersions":
        path = ("dispersions", draw(st.sampled_from(DISPERSIBLE + [key])))
        return _put(data, path, draw(dist_specs)), path
    if where == "sweep":
        path = ("sweep", key)
        value = draw(st.lists(st.one_of(any_value, nudged(key_info(Scenario())[key][0])), max_size=4))
        return _put(data, path, value), path
    path = (("scenario",) if campaign else ()) + tuple(key.split("."))
    old = key_info(Scenario())[key][0]
    value = draw(st.one_of(any_value, nudged(list(old) if isinstance(old, tuple) else old)))
    return _put(data, path, _plain(value)), path


def _plain(v):
    return [_plain(x) for x in v] if isinstance(v, list | tuple) else v


@st.composite
def mutated(draw, base, campaign: bool):
    data, paths = copy.deepcopy(base), []
    for _ in range(draw(st.integers(1, 3))):
        data, path = draw(mutation(data, campaign))
        paths.append(path)
    return data, paths


# ---------------------------------------------------------------- checks

_INDEX = re.compile(r"\[[^\]]*\]")
# Reasons that come from one value's own type or number check (or an unknown
# key): those must blame the path that was mutated, or one inside or above it.
_OWN_VALUE = ("expected a", "expected true", "must be finite", "magnitude must be", "unknown")


def _related(key: str, paths, siblings: bool = False) -> bool:
    """``key`` is a mutated path, or inside or above one (or, with
    ``siblings``, next to one: a new ``dist`` makes its parameters unknown)."""
    k = _INDEX.sub("", key)
    for path in paths:
        p = _INDEX.sub("", _path_str(path))
        if not p or k == p or k.startswith(p + ".") or p.startswith(k + "."):
            return True
        if siblings and len(path) > 1 and k.startswith(_INDEX.sub("", _path_str(path[:-1])) + "."):
            return True
    return False


_PARAMS = ("dist", "low", "high", "mean", "std", "radius", "norm")


def _real_paths(data, campaign: bool) -> set:
    """The dotted paths a message may blame: schema keys and what the data holds."""
    out = {"(file)", *(_INDEX.sub("", _path_str(p)) for p, _ in _nodes(data))}
    sections = {k.rsplit(".", 1)[0] for k in SCHEMA_KEYS} | set(SCHEMA_KEYS)
    if campaign:
        out |= set(TOP_KEYS) | {"retain.failures", "retain.successes"}
        out |= {f"scenario.{k}" for k in sections}
        for k in SCHEMA_KEYS:
            out |= {f"dispersions.{k}", f"sweep.{k}"}
            out |= {f"dispersions.{k}.{a}" for a in ("dist", "low", "high", "mean", "std", "radius", "norm")}
            out |= {f"knowledge.{k}", *(f"knowledge.{k}.{a}" for a in (*_PARAMS, "std_deg"))}
        out |= {"replan.every", "sweep.replan.every"}
        sw = data.get("sweep") if isinstance(data, dict) else None
        out |= {f"sweep.{k}" for k in (sw if isinstance(sw, dict) else ()) if isinstance(k, str)}
    else:
        out |= sections
    return out


def check_error(e: ConfigError, data, paths, campaign: bool) -> None:
    msg = str(e)
    assert msg.splitlines() == [msg] and msg.isprintable(), repr(msg)
    assert isinstance(e.key, str) and isinstance(e.why, str)
    shown = "".join(c if c.isprintable() else repr(c)[1:-1] for c in e.key)
    assert msg.startswith(shown + " = "), msg
    assert len(msg) < 1000, msg
    if not e.key.startswith("sweep (grid point"):
        assert _INDEX.sub("", e.key) in _real_paths(data, campaign), (e.key, msg)
    if e.why.startswith(_OWN_VALUE):
        siblings = e.why.startswith("unknown parameter")
        assert _related(e.key, paths, siblings), (msg, [_path_str(p) for p in paths])


def check_scenario(s: Scenario) -> None:
    for k, v in scenario_values(s).items():
        assert np.all(np.isfinite(v)) and np.all(np.abs(v) <= MAX_MAGNITUDE), (k, v)
    p = s.planner
    for key in ("planner.n_samples", "planner.n_int", "planner.ik_iters"):
        v = getattr(p, key.split(".")[1])
        assert isinstance(v, int) and 1 <= v <= LIMITS[key][0], (key, v)
    assert 0 <= s.guidance.gain_nodes <= LIMITS["guidance.gain_nodes"][0]
    assert 1 <= len(s.arm.dh) <= LIMITS["arm.dh"][0]
    assert math.isfinite(s.chaser.f_max / s.chaser.mass)
    assert 1 <= horizon_steps(s) <= MAX_STEPS
    st_ = plan_static(s)  # the compiled structure, in pure Python
    assert st_.grid.n_steps <= MAX_STEPS + st_.grid.steps_per_lqr and st_.n_window <= st_.grid.n_steps + 1


def check_campaign(c) -> None:
    for k, v in (("scenarios", c.scenarios), ("batch", c.batch), ("seed", c.seed)):
        assert isinstance(v, int) and not isinstance(v, bool), (k, v)
    assert 1 <= c.scenarios and 1 <= c.batch <= MAX_BATCH and 0 <= c.seed <= MAX_SEED
    grid = c.grid()
    assert 1 <= len(grid) <= MAX_GRID and len(grid) * c.scenarios <= MAX_ROWS
    for gp in grid:
        check_scenario(gp.scenario)
    for d in c.dispersions.values():
        for a in d.args:
            assert np.all(np.isfinite(a)) and np.all(np.abs(a) <= MAX_MAGNITUDE)
    # The resolved configuration (what a results file and a Dask worker keep) loads back the same.
    again = campaign_from_dict(yaml.safe_load(c.resolved_yaml()), default_name=c.name)
    assert again.config_hash() == c.config_hash()


def load_campaign_or_error(data, paths):
    try:
        c = campaign_from_dict(data)
    except ConfigError as e:
        check_error(e, data, paths, campaign=True)
        return e
    check_campaign(c)
    return c


# ---------------------------------------------------------------- properties


@settings(FUZZ, max_examples=450)
@given(mutated(SMOKE, campaign=True))
def test_mutated_smoke_campaign_loads_or_names_the_key(case):
    load_campaign_or_error(*case)


@settings(FUZZ, max_examples=300)
@given(mutated(TINY, campaign=True))
def test_mutated_tiny_campaign_loads_or_names_the_key(case):
    load_campaign_or_error(*case)


@settings(FUZZ, max_examples=300)
@given(mutated(KNOWLEDGE, campaign=True))
def test_mutated_knowledge_campaign_loads_or_names_the_key(case):
    """Issue 25: the knowledge: and replan: sections and their sweeps."""
    load_campaign_or_error(*case)


@settings(FUZZ, max_examples=450)
@given(mutated(SCENARIO, campaign=False))
def test_mutated_scenario_loads_or_names_the_key(case):
    data, paths = case
    try:
        s = scenario_from_dict(data)
    except ConfigError as e:
        check_error(e, data, paths, campaign=False)
        return
    check_scenario(s)
    assert scenario_from_dict(scenario_to_dict(s)) == s


# ---------------------------------------------------------------- the crash classes found


def _smoke(**changes):
    d = copy.deepcopy(SMOKE)
    for path, v in changes.items():
        _put(d, tuple(path.split("__")), v)
    return d


# What each did before the fix (issue 15, measured on the loaders of commit a37097b).
FOUND = [
    # TypeError: unhashable type (dispersions.parse looked the name up in a dict)
    ({"dispersions__chaser.r0__dist": [1]}, "dispersions.chaser.r0.dist", "unknown distribution"),
    ({"dispersions__chaser.r0__dist": {"a": 1}}, "dispersions.chaser.r0.dist", "unknown distribution"),
    # OverflowError: cannot convert float infinity to integer (guidance.whole_multiple: 5 / 1e-320)
    ({"scenario__guidance__dt": 1e-320}, "scenario.guidance.dt", ">= 1e-12"),
    # Loaded; then the same OverflowError in scenario.plan_static (guidance.make_grid: 24 x 1e308)
    ({"scenario__planner__dt_int": 1e308}, "scenario.planner.dt_int", "magnitude"),
    # Loaded, with a time grid of 2e12 to 3e307 steps (memory)
    ({"scenario__guidance__dt": 1e-9}, "scenario.guidance.t_max", f"<= {MAX_STEPS} steps"),
    ({"scenario__guidance__t_max": 1e308}, "scenario.guidance.t_max", "magnitude"),
    ({"scenario__capture__window": [0, 1e11]}, "scenario.capture.window", "horizon"),
    # OverflowError: int too large to convert to float
    ({"scenario__chaser__mass": 10**400}, "scenario.chaser.mass", "magnitude"),
    ({"scenario__chaser__r0": [10**400, 0, 0]}, "scenario.chaser.r0", "magnitude"),
    ({"scenario__planner__weights__position": 10**400}, "scenario.planner.weights.position", "magnitude"),
    ({"dispersions__chaser.r0__radius": [1, 10**400]}, "dispersions.chaser.r0.radius", "magnitude"),
    # numpy.linalg.LinAlgError: eigenvalues did not converge (an inertia of 1e308 overflowed)
    (
        {"scenario__target__inertia": [[1e308, 0, 0], [0, 1e308, 0], [0, 0, 1e308]]},
        "scenario.target.inertia",
        "",
    ),
    # Loaded, and overflowed later: u_max = F_MAX / m_c = inf; shell radius³ = inf
    ({"scenario__chaser__mass": 5e-324}, "scenario.chaser.mass", ">= 1e-12"),
    ({"dispersions__chaser.r0__radius": [1, 1e308]}, "dispersions.chaser.r0.radius", "magnitude"),
    # Loaded: strings and bools inside lists were read as numbers; None as NaN ("must be finite")
    ({"scenario__chaser__r0": ["1", "2", "3"]}, "scenario.chaser.r0", "expected a 1-d list of numbers"),
    ({"scenario__chaser__r0": [True, False, True]}, "scenario.chaser.r0", "expected a 1-d list"),
    ({"scenario__chaser__v0": [None, 0, 0]}, "scenario.chaser.v0", "expected a 1-d list"),
    ({"dispersions__target.omega0__norm": [True, 1]}, "dispersions.target.omega0.norm", "expected a number"),
    # Loaded: counts that exhaust memory (or overflow an int64) long before they are useful
    ({"scenario__planner__n_samples": 10**30}, "scenario.planner.n_samples", "must be <= 65536"),
    ({"scenario__planner__n_int": 10**6}, "scenario.planner.n_int", "must be <= 1000"),
    ({"scenario__planner__ik_iters": 2**40}, "scenario.planner.ik_iters", "must be <= 10000"),
    ({"scenario__guidance__gain_nodes": 10**20}, "scenario.guidance.gain_nodes", "must be <= 4096"),
    ({"seed": 2**64}, "seed", "must be <= 9223372036854775807"),
    ({"scenarios": 10**12}, "scenarios", f"must be <= {MAX_ROWS}"),
    ({"batch": 10**9}, "batch", f"must be <= {MAX_BATCH}"),
    ({"batch": 16384, "scenario__guidance__t_max": 20000.0}, "batch", "GiB"),
    ({"sweep": {"guidance.k_p": [0.01] * 200, "guidance.k_h": [1.0] * 200}}, "sweep.guidance.k_h", "grid"),
    ({"scenarios": 10**6, "sweep": {"guidance.k_p": [0.01] * 200}}, "scenarios", "grid points"),
    # Loaded as the default: a falsy value where a mapping is expected
    ({"scenario": []}, "scenario", "expected a mapping"),
    ({"retain": 0}, "retain", "expected a mapping"),
    # Loaded: h5py cuts a path at a NUL and would have written the file "a"
    ({"output": "a\x00.h5"}, "output", "NUL"),
]


@pytest.mark.parametrize("change,key,why", FOUND, ids=[f[1] for f in FOUND])
def test_found_crashes_are_config_errors(change, key, why):
    with pytest.raises(ConfigError) as e:
        campaign_from_dict(_smoke(**change))
    assert e.value.key == key and why in str(e.value), str(e.value)
    assert str(e.value).splitlines() == [str(e.value)]


def test_messages_are_one_short_line():
    with pytest.raises(ConfigError) as e:  # a key with a newline (YAML: "ma\nss": 1)
        scenario_from_dict({"chaser": {"ma\nss": 1}})
    assert str(e.value) == "chaser.ma\\nss = 1: unknown key; did you mean 'mass'?"
    with pytest.raises(ConfigError) as e:  # a long value is abbreviated
        scenario_from_dict({"chaser": {"r0": list(range(10_000))}})
    assert len(str(e.value)) < 300 and "..." in str(e.value)
    with pytest.raises(ConfigError) as e:  # not even a mapping
        scenario_from_dict([1, 2])
    assert e.value.key == "(file)"


def test_bounds_admit_every_shipped_campaign_and_the_bound_itself():
    for f in sorted((ROOT / "campaigns").glob("*.yaml")):
        check_campaign(campaign_from_dict(yaml.safe_load(f.read_text()), default_name=f.stem))
    at_bound = {
        "planner": {"n_samples": 65536, "n_int": 1000, "ik_iters": 10000},
        "guidance": {"gain_nodes": 4096},
    }
    s = scenario_from_dict(at_bound)
    check_scenario(s)
    camp = campaign_from_dict({"seed": MAX_SEED, "batch": 1, "scenarios": MAX_ROWS, "scenario": at_bound})
    assert camp.batch == 1 and camp.seed == MAX_SEED
    # The thesis-scale study: N_S 1024, N_int 100, a few thousand scenarios in batches of 4096.
    campaign_from_dict(
        {"scenarios": 5000, "batch": 4096, "scenario": {"planner": {"n_samples": 1024, "n_int": 100}}}
    )


# ---------------------------------------------------------------- the command line

BAD_FILES = [
    "dispersions:\n  chaser.r0: {dist: [shell], radius: [30, 100]}\n",  # was TypeError
    "scenario:\n  guidance: {dt: 1.0e-320}\n",  # was OverflowError
    "scenario:\n  chaser: {mass: " + "9" * 5000 + "}\n",  # an int Python will not read
    'scenario:\n  chaser: {"ma\\nss": 1}\n',  # a newline in a key
]


@pytest.mark.parametrize("text", BAD_FILES, ids=["dist-list", "tiny-dt", "5000-digits", "newline-key"])
def test_validate_rejects_fuzz_found_files_in_one_line(text, tmp_path, capsys):
    f = tmp_path / "bad.yaml"
    f.write_text(text)
    assert cli.main(["validate", str(f)]) == 2
    out, err = capsys.readouterr()
    lines = err.strip().splitlines()
    assert out == "" and len(lines) == 1 and lines[0].startswith("jaxplan: error: "), err
    assert "Traceback" not in err
