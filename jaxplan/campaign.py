"""Campaign files (SPEC §3.1): a base scenario, dispersions and a sweep grid.

A campaign file is YAML with these top-level keys (every one optional):

- ``name`` (str): a label, default the file's stem;
- ``seed`` (int ≥ 0, default 0): root of every random draw;
- ``scenarios`` (int ≥ 1, default 100): random scenarios per grid point;
- ``scenario`` (mapping): the base scenario, the sections of a scenario file;
- ``dispersions`` (mapping): dotted scenario key → distribution
  (``jaxplan.dispersions``);
- ``sweep`` (mapping): dotted scenario key → list of values; the grid is
  their cartesian product, in the order written (the last key varies
  fastest);
- ``output`` (str, default ``results/<name>.h5``): the results file, relative
  to the current directory;
- ``batch`` (int ≥ 1, default 64): the compiled batch width. Every chunk is
  run in batches of exactly this many scenarios (the last one padded), so the
  results do not depend on ``--chunk``: XLA may round differently for
  different batch shapes;
- ``retain`` (mapping, default ``{failures: 20, successes: 3}``): per grid
  point, how many failed and successful scenarios keep their trajectories in
  ``/trajectories``.
- ``stop`` (mapping, optional): a stopping rule (``jaxplan.stopping``), one
  of ``ci_half_width: H`` or ``demonstrate: {failure_rate: P, confidence:
  C}``, with ``max_scenarios: M`` (required, >= ``scenarios``) and
  ``block: B`` (default ``scenarios``). Each grid point then runs blocks of
  B scenarios until the rule is met, shown unreachable, or M is reached; the
  file has M rows per grid point (``scenarios`` resolves to M).

Everything is checked before anything runs; each error names the dotted key
and the value (``ConfigError``). Counts are bounded (``MAX_*`` below and
``config.LIMITS``): far above any useful campaign, below where a run
exhausts memory or an index overflows.
"""

from __future__ import annotations

import dataclasses
import difflib
import hashlib
import itertools
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from . import dispersions as disp
from . import knowledge as know
from ._numbers import NotANumber, as_float
from .config import ConfigError, _section, horizon_steps, validate_scenario
from .guidance import whole_multiple
from .scenario import STATIC_KEYS, Scenario, dispersible_keys, get_value, key_info, set_value

__all__ = ["Campaign", "GridPoint", "load_campaign", "campaign_from_dict", "is_campaign", "scenario_to_dict"]

TOP_KEYS = (
    "name",
    "seed",
    "scenarios",
    "scenario",
    "dispersions",
    "sweep",
    "output",
    "batch",
    "retain",
    "stop",
    "knowledge",
    "replan",
)
DEFAULT_RETAIN = {"failures": 20, "successes": 3}

# Upper bounds (SPEC §4), far above any useful campaign (campaigns/ and
# benchmarks/ in brackets) and below where a run exhausts memory or an index
# overflows. See also ``config.LIMITS`` for the scenario's own counts.
MAX_SEED = 2**63 - 1  # jax.random.key takes a signed 64-bit seed
MAX_BATCH = 16384  # compiled batch width per device [8-400]
MAX_GRID = 10_000  # sweep grid points: each is validated here and is its own group of the file [9]
MAX_ROWS = 100_000_000  # scenarios x grid points: rows of the results file, int32 indices [1000-10000]
# One batch's working memory per device, estimated from XLA's memory analysis
# of the compiled default planner: about 500 B per guidance step and 500 B per
# NOISBPP sample, per scenario (bench.yaml: 100 x (2225 + 256) x 500 B = 124 MB).
BYTES_PER_STEP = 500
BYTES_PER_SAMPLE = 500
MAX_BATCH_BYTES = 32 * 2**30


@dataclass(frozen=True)
class GridPoint:
    index: int
    values: dict  # dotted key -> swept value
    scenario: Scenario
    knowledge: dict = field(default_factory=dict)  # scenario key -> Dispersion of its estimate's error
    replan: float | None = None  # re-plan period, s (None: one plan at t_start)


@dataclass(frozen=True)
class Campaign:
    name: str
    seed: int
    scenarios: int
    scenario: Scenario
    dispersions: dict  # dotted key -> Dispersion
    dispersions_spec: dict  # as written (normalised), for the resolved config
    sweep: dict  # dotted key -> list of values
    output: str
    batch: int
    retain: dict = field(default_factory=lambda: dict(DEFAULT_RETAIN))
    stop: dict | None = None  # normalised stopping rule (``_stop``), or None
    knowledge: dict = field(default_factory=dict)  # scenario key -> Dispersion of its estimate's error
    knowledge_spec: dict = field(default_factory=dict)  # as written (normalised)
    replan: float | None = None  # ``replan.every``, s, or None

    def grid(self) -> list[GridPoint]:
        """The grid points (computed once; the campaign is immutable)."""
        cached = self.__dict__.get("_grid")
        if cached is not None:
            return cached
        keys = list(self.sweep)
        points = []
        for i, combo in enumerate(itertools.product(*(self.sweep[k] for k in keys))):
            s, kn, rp = self.scenario, dict(self.knowledge), self.replan
            for k, v in zip(keys, combo, strict=True):
                if k == "replan.every":
                    rp = v
                elif k.startswith("knowledge."):
                    name, par = k[len("knowledge.") :].rsplit(".", 1)
                    d = kn[name]
                    args = list(d.args)
                    args[know.parameters(d).index(par)] = np.asarray(v, float)
                    kn[name] = disp.Dispersion(d.dist, tuple(args))
                else:
                    s = set_value(s, k, v)
            points.append(GridPoint(i, dict(zip(keys, combo, strict=True)), s, kn, rp))
        points = points or [GridPoint(0, {}, self.scenario, dict(self.knowledge), self.replan)]
        object.__setattr__(self, "_grid", points)
        return points

    def resolved(self) -> dict:
        """The campaign with every default filled in (plain YAML types)."""
        return {
            "name": self.name,
            "seed": self.seed,
            "scenarios": self.scenarios,
            "batch": self.batch,
            "output": self.output,
            "retain": dict(self.retain),
            "scenario": scenario_to_dict(self.scenario),
            "dispersions": self.dispersions_spec,
            "sweep": {k: [_plain(x) for x in v] for k, v in self.sweep.items()},
            **({"stop": self.stop} if self.stop else {}),  # absent: the hash of older files holds
            **({"knowledge": self.knowledge_spec} if self.knowledge_spec else {}),
            **({"replan": {"every": self.replan}} if self.replan is not None else {}),
        }

    def resolved_yaml(self) -> str:
        return yaml.safe_dump(self.resolved(), sort_keys=False, default_flow_style=None, width=100)

    def config_hash(self) -> str:
        """SHA-256 of the resolved campaign, without ``output``, ``name``,
        ``scenario.arm.preset`` and ``scenario.planner.cloud_precision`` at
        its default (none changes a result)."""
        r = self.resolved()
        r.pop("output")
        r.pop("name")
        # ``arm.preset`` only names where the arm's values came from, and
        # every value is hashed: left out, the files written before presets
        # (issue 22) keep their hash and can still be resumed.
        r["scenario"]["arm"].pop("preset", None)
        # ``planner.cloud_precision`` (issue 24) at its default, float64, is
        # the computation of the files written before the key: left out, they
        # keep their hash (no outcome column was added with it).
        if r["scenario"]["planner"].get("cloud_precision") == "float64":
            r["scenario"]["planner"].pop("cloud_precision")
        return hashlib.sha256(json.dumps(r, sort_keys=True).encode()).hexdigest()


def _plain(v):
    """Tuples, lists and arrays as (nested) lists: plain YAML types."""
    if isinstance(v, np.ndarray):
        return v.tolist()
    if isinstance(v, list | tuple):
        return [_plain(x) for x in v]
    return v


def scenario_to_dict(s: Scenario) -> dict:
    """A ``Scenario`` as nested plain mappings (every key, YAML-ready)."""
    out = {}
    for f in dataclasses.fields(s):
        v = getattr(s, f.name)
        out[f.name] = scenario_to_dict(v) if dataclasses.is_dataclass(v) else _plain(v)
    return out


def is_campaign(data: Any) -> bool:
    """A mapping with any campaign-only top-level key is a campaign file."""
    return isinstance(data, dict) and any(k in data for k in TOP_KEYS)


def _int(key, v, lo, hi=None, why=""):
    if not isinstance(v, int) or isinstance(v, bool):
        raise ConfigError(key, v, "expected an integer")
    if v < lo:
        raise ConfigError(key, v, f"must be >= {lo}")
    if hi is not None and v > hi:
        raise ConfigError(key, v, f"must be <= {hi} ({why})")
    return v


def _mapping(data: dict, key: str, what: str) -> dict:
    v = data.get(key)
    if v is None:
        return {}
    if not isinstance(v, dict):
        raise ConfigError(key, v, f"expected a mapping {what}")
    return v


def _text(key: str, v, what: str) -> str:
    if not isinstance(v, str) or not v:
        raise ConfigError(key, v, f"expected {what}")
    if "\0" in v:
        raise ConfigError(key, v, "must not contain a NUL character (it ends a file path)")
    return v


def campaign_from_dict(data: dict | None, default_name: str = "campaign") -> Campaign:
    """Build and check a campaign (raises ``ConfigError``)."""
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise ConfigError("(file)", data, "expected a mapping of top-level keys")
    for k in data:
        if k not in TOP_KEYS:
            close = difflib.get_close_matches(str(k), TOP_KEYS, n=1)
            if not close:
                close = difflib.get_close_matches(str(k), [f.name for f in dataclasses.fields(Scenario)], n=1)
                hint = f"; scenario sections go under 'scenario:' ('{close[0]}')" if close else ""
            else:
                hint = f"; did you mean '{close[0]}'?"
            raise ConfigError(
                str(k), data[k], "unknown top-level key" + (hint or f"; known: {', '.join(TOP_KEYS)}")
            )
    name = _text("name", data.get("name", default_name), "a non-empty string")
    seed = _int("seed", data.get("seed", 0), 0, MAX_SEED, "jax.random.key takes a signed 64-bit seed")
    n_scen = _int("scenarios", data.get("scenarios", 100), 1, MAX_ROWS, "rows of the results file")
    batch = _int("batch", data.get("batch", 64), 1, MAX_BATCH, "compiled batch width per device")
    output = _text("output", data.get("output", f"results/{name}.h5"), "a file path")
    retain = dict(DEFAULT_RETAIN)
    r = _mapping(data, "retain", "{failures: N, successes: M}")
    for k, v in r.items():
        if k not in retain:
            raise ConfigError(f"retain.{k}", v, "unknown key; expected 'failures' or 'successes'")
        retain[k] = _int(f"retain.{k}", v, 0)

    stop = _stop(data, n_scen)
    if stop:
        n_scen = stop["max_scenarios"]  # the rows of each grid point

    sc = _mapping(data, "scenario", "of sections")
    base = _section("scenario", sc, Scenario())
    validate_scenario(base, "scenario")

    # Dispersions: dispersible keys only, each checked against its base shape.
    dspec = _mapping(data, "dispersions", "of scenario key -> distribution")
    dkeys = dispersible_keys(base)
    all_keys = list(key_info(base))
    dparsed, dnorm = {}, {}
    for k, spec in dspec.items():
        _check_known(f"dispersions.{k}", k, spec, all_keys)
        if k not in dkeys:
            why = (
                "sets the compiled structure and cannot be dispersed; sweep it instead"
                if k in STATIC_KEYS
                else "is not a number that can be dispersed"
            )
            raise ConfigError(f"dispersions.{k}", spec, why)
        if k == "arm.qddd_max" and not np.any(np.asarray(base.arm.qddd_max) > 0):
            raise ConfigError(
                f"dispersions.{k}",
                spec,
                "disperses a jerk limit the scenario does not have (arm.qddd_max is 0)",
            )
        try:
            dparsed[k] = disp.parse(f"dispersions.{k}", spec, np.asarray(get_value(base, k), dtype=float))
        except disp.DispersionError as e:
            raise ConfigError(e.key, e.value, e.why) from None
        dnorm[k] = {
            "dist": spec["dist"],
            **{a: _plain(spec[a]) for a in disp.DISTRIBUTIONS[spec["dist"]]},
        }

    # Sweep: every value must give a valid scenario.
    sw = _mapping(data, "sweep", "of scenario key -> list of values")
    sweep = {}
    n_grid = 1
    kparsed, knorm = _knowledge(data, base)
    if kparsed and base.chaser.mode == "free-floating":
        raise ConfigError(
            "knowledge",
            dict(data["knowledge"]),
            "planning on estimates is not built for chaser.mode free-floating yet",
        )
    replan = _replan("replan", _mapping(data, "replan", "{every: S}"))
    for k, values in sw.items():
        if isinstance(k, str) and (k == "replan.every" or k.startswith("knowledge.")):
            sweep[k] = _sweep_knowledge(k, values, kparsed, knorm, replan)
            n_grid *= len(values)
            continue
        _check_known(f"sweep.{k}", k, values, all_keys)
        if k in dspec:
            raise ConfigError(f"sweep.{k}", values, "is also dispersed; a key is either swept or dispersed")
        if k == "arm.preset":  # a grid point would change the label, not the arm's values
            raise ConfigError(
                f"sweep.{k}", values, "names a whole arm and cannot be swept; run a campaign per arm"
            )
        if not isinstance(values, list) or not values:
            raise ConfigError(f"sweep.{k}", values, "expected a non-empty list of values")
        n_grid *= len(values)
        if n_grid > MAX_GRID:  # before validating (and building) a grid of that size
            raise ConfigError(
                f"sweep.{k}",
                values,
                f"makes a grid of {n_grid} points; must be <= {MAX_GRID} (each grid point is a scenario "
                "validated here and its own group of the results file)",
            )
        if n_grid * n_scen > MAX_ROWS:
            raise ConfigError(
                "scenarios",
                n_scen,
                f"x {n_grid} grid points must be <= {MAX_ROWS} (rows of the results file)",
            )
        section, _, rest = k.partition(".")
        typed = []
        for i, v in enumerate(values):
            nested: dict = {}
            cur = nested
            parts = rest.split(".")
            for p in parts[:-1]:
                cur = cur.setdefault(p, {})
            cur[parts[-1]] = v
            merged = _merge(sc, {section: nested})
            try:
                s_i = _section("scenario", merged, Scenario())
                validate_scenario(s_i, "scenario")
            except ConfigError as e:
                raise ConfigError(f"sweep.{k}[{i}]", v, f"{e.why} (as {e.key})") from None
            _same_arm(f"sweep.{k}[{i}]", v, set_value(base, k, get_value(s_i, k)).arm, s_i.arm)
            typed.append(get_value(s_i, k))
        sweep[k] = typed

    camp = Campaign(
        name=name,
        seed=seed,
        scenarios=n_scen,
        scenario=base,
        dispersions=dparsed,
        dispersions_spec=dnorm,
        sweep=sweep,
        output=output,
        batch=batch,
        retain=retain,
        stop=stop,
        knowledge=kparsed,
        knowledge_spec=knorm,
        replan=replan,
    )
    for gp in camp.grid():  # every grid point validated as a whole
        try:
            validate_scenario(gp.scenario, "scenario")
        except ConfigError as e:
            raise ConfigError(
                f"sweep (grid point {gp.index}: {gp.values})", e.value, f"{e.key}: {e.why}"
            ) from None
        _check_replan(gp, sweep.get("replan.every"))
        _check_knowledge(gp, knorm)
    _check_batch_memory(camp)
    return camp


def _knowledge(data: dict, base: Scenario) -> tuple[dict, dict]:
    """The ``knowledge`` section: scenario key -> Dispersion of its estimate's
    error (``jaxplan.knowledge``), and the section as written (normalised)."""
    kspec = _mapping(data, "knowledge", "of scenario key -> distribution of its estimate's error")
    parsed, norm = {}, {}
    for k, spec in kspec.items():
        try:
            base_v = np.asarray(get_value(base, k), dtype=float) if k in know.KNOWABLE else np.zeros(())
            d = know.parse(f"knowledge.{k}", k, spec, base_v)
        except disp.DispersionError as e:
            raise ConfigError(e.key, e.value, e.why) from None
        parsed[k] = d
        norm[k] = {"dist": d.dist, **{a: _plain(spec[a]) for a in know.parameters(d)}}
    return parsed, norm


def _replan(key: str, r: dict) -> float | None:
    """The re-plan period ``replan.every`` (s), or None."""
    for k, v in r.items():
        if k != "every":
            raise ConfigError(f"{key}.{k}", v, "unknown key; expected 'every' (the re-plan period, s)")
    if "every" not in r:
        if r:
            raise ConfigError(f"{key}.every", None, "required: the re-plan period, s")
        return None
    return _period(f"{key}.every", r["every"])


def _period(key: str, v) -> float | None:
    """One re-plan period (s), or None (null: one plan at t_start)."""
    if v is None:
        return None
    try:
        x = as_float(v)
    except NotANumber as e:
        raise ConfigError(key, v, f"{e} (a re-plan period in s, or null: one plan)") from None
    if x <= 0:
        raise ConfigError(key, v, "expected a re-plan period in s, > 0 (or null: one plan)")
    return x


def _sweep_knowledge(k: str, values, kparsed: dict, knorm: dict, replan) -> list:
    """The values of a swept ``replan.every`` or ``knowledge.<key>.<parameter>``."""
    if not isinstance(values, list) or not values:
        raise ConfigError(f"sweep.{k}", values, "expected a non-empty list of values")
    if k == "replan.every":
        if replan is not None:
            raise ConfigError(
                f"sweep.{k}", values, "is also given as replan.every; it is either swept or set"
            )
        return [_period(f"sweep.{k}[{i}]", v) for i, v in enumerate(values)]
    name, _, par = k[len("knowledge.") :].rpartition(".")
    if name not in kparsed:
        raise ConfigError(
            f"sweep.{k}",
            values,
            "sweeps a parameter of a knowledge: entry there is not"
            + (
                f"; knowledge: has {', '.join(kparsed)}"
                if kparsed
                else "; the campaign has no knowledge: section"
            ),
        )
    d = kparsed[name]
    if par not in know.parameters(d):
        raise ConfigError(
            f"sweep.{k}", values, f"'{d.dist}' has no parameter '{par}'; it has {list(know.parameters(d))}"
        )
    out = []
    for i, v in enumerate(values):
        try:  # one number: it applies to every axis (entry), and the grid keeps one column
            x = as_float(v)
        except NotANumber as e:
            raise ConfigError(f"sweep.{k}[{i}]", v, f"{e} (one number, for every axis or entry)") from None
        try:
            know.parse(f"sweep.{k}[{i}]", name, {**knorm[name], par: x}, np.zeros(3))
        except disp.DispersionError as e:
            raise ConfigError(f"sweep.{k}[{i}]", v, e.why) from None
        out.append(x)
    return out


def _check_knowledge(gp: GridPoint, kspec: dict) -> None:
    """Every grid point's knowledge distributions, with their swept
    parameters together (a swept low against a swept high)."""
    for name, d in gp.knowledge.items():
        spec = {
            "dist": d.dist,
            **{a: np.asarray(x).tolist() for a, x in zip(know.parameters(d), d.args, strict=True)},
        }
        try:
            know.parse(f"knowledge.{name}", name, spec, np.zeros(3))
        except disp.DispersionError as e:
            swept = {k: v for k, v in gp.values.items() if k.startswith(f"knowledge.{name}.")}
            raise ConfigError(f"sweep (grid point {gp.index}: {swept})", kspec[name], e.why) from None


def _check_replan(gp: GridPoint, swept=None) -> None:
    """``replan.every`` is a whole number of guidance steps and of Δt_int:
    the arm is re-planned at its waypoints (``planner.knowledge``)."""
    if gp.replan is None:
        return
    key = "replan.every" if swept is None else f"sweep.replan.every[{swept.index(gp.replan)}]"
    g, pl = gp.scenario.guidance, gp.scenario.planner
    if whole_multiple(gp.replan, g.dt) is None:
        raise ConfigError(
            key, gp.replan, f"is not a whole multiple of the guidance step guidance.dt = {g.dt} s"
        )
    if whole_multiple(gp.replan, pl.dt_int) is None:
        raise ConfigError(
            key,
            gp.replan,
            f"is not a whole multiple of planner.dt_int = {pl.dt_int} s "
            "(the arm is re-planned at its waypoints)",
        )
    if not gp.knowledge:
        raise ConfigError(
            key, gp.replan, "re-plans on fresh estimates, but the campaign has no knowledge: section"
        )


def _same_arm(key: str, value, swept, parsed) -> None:
    """A swept arm key sets that key alone: refuse a value under which the
    arm's defaulted keys would change too (a DH table of another length, or
    limits that move the default q0), since a grid point changes one key."""
    moved = [f.name for f in dataclasses.fields(parsed) if getattr(swept, f.name) != getattr(parsed, f.name)]
    if moved:
        raise ConfigError(
            key,
            value,
            f"would change the arm's defaulted keys too ({', '.join('arm.' + m for m in moved)}); "
            "give them under scenario.arm, or run a campaign per arm",
        )


STOP_RULES = ("ci_half_width", "demonstrate")


def _fraction(key: str, v, hi: float = 1.0) -> float:
    if not isinstance(v, int | float) or isinstance(v, bool) or not 0 < v < hi:
        raise ConfigError(key, v, f"expected a number strictly between 0 and {hi:g}")
    return float(v)


def _stop(data: dict, n_scen: int) -> dict | None:
    """The ``stop`` section, normalised: one rule, ``max_scenarios``, ``block``."""
    st = data.get("stop")
    if st is None:
        return None
    if not isinstance(st, dict):
        raise ConfigError(
            "stop", st, "expected a mapping {ci_half_width: H | demonstrate: {...}, max_scenarios: M}"
        )
    for k, v in st.items():
        if k not in (*STOP_RULES, "max_scenarios", "block"):
            hint = difflib.get_close_matches(str(k), [*STOP_RULES, "max_scenarios", "block"], n=1)
            raise ConfigError(
                f"stop.{k}", v, "unknown key" + (f"; did you mean '{hint[0]}'?" if hint else "")
            )
    rules = [k for k in STOP_RULES if k in st]
    if len(rules) != 1:
        raise ConfigError("stop", st, "expected exactly one rule: ci_half_width or demonstrate")
    if "max_scenarios" not in st:
        raise ConfigError("stop.max_scenarios", None, "required with a stopping rule: the cap per grid point")
    m = _int("stop.max_scenarios", st["max_scenarios"], n_scen, MAX_ROWS, "rows of the results file")
    block = _int("stop.block", st.get("block", n_scen), 1, m, "at most max_scenarios")
    out: dict = {}
    if rules[0] == "ci_half_width":
        out["ci_half_width"] = _fraction("stop.ci_half_width", st["ci_half_width"], 0.5)
    else:
        d = st["demonstrate"]
        if not isinstance(d, dict):
            raise ConfigError("stop.demonstrate", d, "expected a mapping {failure_rate: P, confidence: C}")
        for k in d:
            if k not in ("failure_rate", "confidence"):
                raise ConfigError(
                    f"stop.demonstrate.{k}", d[k], "unknown key; expected failure_rate or confidence"
                )
        if "failure_rate" not in d:
            raise ConfigError(
                "stop.demonstrate.failure_rate", None, "required: the serious-failure rate to show"
            )
        out["demonstrate"] = {
            "failure_rate": _fraction("stop.demonstrate.failure_rate", d["failure_rate"]),
            "confidence": _fraction("stop.demonstrate.confidence", d.get("confidence", 0.95)),
        }
    out["max_scenarios"], out["block"] = m, block
    return out


def _check_batch_memory(camp: Campaign) -> None:
    """One batch of the most demanding grid point fits MAX_BATCH_BYTES."""
    per = max(
        BYTES_PER_STEP * horizon_steps(gp.scenario) + BYTES_PER_SAMPLE * gp.scenario.planner.n_samples
        for gp in camp.grid()
    )
    if camp.batch * per > MAX_BATCH_BYTES:
        raise ConfigError(
            "batch",
            camp.batch,
            f"a batch needs about {camp.batch * per / 2**30:.3g} GiB per device ({per / 2**20:.3g} MiB per "
            f"scenario: guidance steps x {BYTES_PER_STEP} B + planner.n_samples x {BYTES_PER_SAMPLE} B); "
            f"must be <= {MAX_BATCH_BYTES // 2**30} GiB: lower batch",
        )


def _check_known(where: str, key: str, value, all_keys) -> None:
    """Reject a dotted key that is not a scenario key, with a suggestion."""
    if key not in all_keys:
        close = difflib.get_close_matches(str(key), all_keys, n=1)
        hint = f"; did you mean '{close[0]}'?" if close else ""
        raise ConfigError(where, value, "unknown scenario key" + hint)


def _merge(a: dict, b: dict) -> dict:
    out = dict(a)
    for k, v in b.items():
        out[k] = _merge(out[k], v) if isinstance(v, dict) and isinstance(out.get(k), dict) else v
    return out


def load_campaign(path: str | Path) -> Campaign:
    """Read and check a campaign file."""
    from .config import read_yaml

    path = Path(path)
    return campaign_from_dict(read_yaml(path), default_name=path.stem)
