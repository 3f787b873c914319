"""``jaxplan tune``: planner and guidance settings that raise capture success
over a campaign's dispersions, by evolution strategies fed to optax.

The objective is the campaign's own success (no serious failure, the
executable-plans definition of issue 12) averaged over a training set of
scenarios. It is a step function of the settings: the planner keeps the
arg-min of its sampled costs, so its gradient is zero almost everywhere.
The estimator works through that:

- **Antithetic evolution strategies.** The tuned keys live in an
  unconstrained vector z (below). Each step draws P directions ε_p ~ N(0, I)
  and evaluates the training success at z + σε_p and z − σε_p; the search
  gradient of the Gaussian-smoothed objective E[F(z + σε)] is
  ĝ = Σ_p (F(z + σε_p) − F(z − σε_p)) ε_p / (2σP) (Salimans et al. 2017).
- **Common random numbers.** Every evaluation plans the *same* training
  scenarios with the *same* planner keys (both derive from the scenario's
  row), so F(z + σε) − F(z − σε) counts only the scenarios whose outcome the
  change of settings flips, not fresh sampling noise.
- ``optax.adam`` takes −ĝ (ascent), so the step length follows the learning
  rate rather than the estimate's scale.

Domains: a positive key is tuned as z = ln x (it cannot change sign and a
step is a relative change); ``planner.limit_margin`` in (0, 1] and
``chaser.fov_deg`` in (0, 180) through a logistic map; the other keys must
start positive. Only scalar traced numbers can be tuned (not a compiled
count, a string, a vector, or a key the campaign disperses or sweeps).

Training and held-out sets: the training scenarios are rows 10⁹, 10⁹ + 1,
... of the campaign's seed and grid point, which no campaign can reach (a
results file has at most 10⁸ rows), so they are independent of the held-out
set, the campaign's own rows 0 .. M−1. The optimiser never sees the
held-out outcomes: the kept values are those of the step with the best
smoothed training success (the centre and its 2P neighbours; the earliest
on a tie). The held-out curve is drawn for
the reader only.
"""

from __future__ import annotations

import dataclasses
import math
import sys
import time
from pathlib import Path

import numpy as np

from .campaign import Campaign
from .scenario import STATIC_KEYS, dispersible_keys, get_value, key_info, set_value
from .stats import mcnemar_p, wilson

__all__ = ["TuneError", "TuneResult", "tunable_keys", "check_keys", "evaluate", "tune", "TRAIN_ROW0"]

TRAIN_ROW0 = 1_000_000_000  # first training row: above the 1e8 rows a results file can hold

# Keys bounded above: (lower, upper) of the logistic map.
_BOUNDED = {"planner.limit_margin": (0.0, 1.0), "chaser.fov_deg": (0.0, 180.0)}


class TuneError(ValueError):
    """A bad ``tune``/``sensitivity`` request: one line naming the key."""


@dataclasses.dataclass(frozen=True)
class Param:
    key: str
    x0: float
    lo: float | None = None  # logistic map on (lo, hi); None: log map
    hi: float | None = None

    def to_z(self, x: float) -> float:
        if self.lo is None:
            return math.log(x)
        u = min(max((x - self.lo) / (self.hi - self.lo), 1e-12), 1.0 - 1e-12)
        return math.log(u / (1.0 - u))

    def to_x(self, z: float) -> float:
        if self.lo is None:
            return math.exp(z)
        return self.lo + (self.hi - self.lo) / (1.0 + math.exp(-z))


def tunable_keys(camp: Campaign, g: int = 0) -> list[str]:
    """Scalar traced numbers of grid point ``g`` that the campaign neither
    disperses nor sweeps."""
    s = camp.grid()[g].scenario
    swept = set(camp.sweep) if getattr(camp, "sweep", None) else set()
    return [
        k
        for k in dispersible_keys(s)
        if np.ndim(get_value(s, k)) == 0 and k not in camp.dispersions and k not in swept
    ]


def _why_not(camp: Campaign, s, key: str, what: str) -> str | None:
    """Why ``key`` cannot be a traced scalar design parameter, or None."""
    info = key_info(s)
    if key not in info:
        import difflib

        close = difflib.get_close_matches(key, list(info), n=1)
        hint = f"; did you mean '{close[0]}'?" if close else ""
        return f"{what}: '{key}' is not a scenario key{hint}"
    v = info[key][0]
    if key in STATIC_KEYS or key not in dispersible_keys(s):
        kind = (
            "a string" if isinstance(v, str) else "a switch" if isinstance(v, bool) else "not a traced number"
        )
        return (
            f"{what}: '{key}' = {v!r} is {kind}: it sets the compiled program's structure, "
            "so it has no derivative; sweep it instead"
        )
    if key in camp.dispersions:
        return f"{what}: '{key}' is dispersed in campaign '{camp.name}': each scenario draws its own value"
    if key in (getattr(camp, "sweep", None) or {}):
        return f"{what}: '{key}' is swept in campaign '{camp.name}': each grid point sets its own value"
    return None


def check_keys(camp: Campaign, keys, g: int = 0) -> list[Param]:
    """The ``Param`` of each tuned key, or ``TuneError`` naming the first bad one."""
    if not keys:
        raise TuneError("--keys: name at least one scenario key to tune, e.g. planner.weights.position")
    if len(set(keys)) != len(keys):
        dup = next(k for k in keys if keys.count(k) > 1)
        raise TuneError(f"--keys: '{dup}' is named twice")
    s = camp.grid()[g].scenario
    out = []
    for k in keys:
        why = _why_not(camp, s, k, "--keys")
        if why:
            raise TuneError(why)
        v = get_value(s, k)
        if np.ndim(v) != 0:
            raise TuneError(f"--keys: '{k}' holds {np.size(v)} numbers; tune takes scalar keys")
        x0 = float(v)
        if k in _BOUNDED:
            out.append(Param(k, x0, *_BOUNDED[k]))
            continue
        if not x0 > 0:
            raise TuneError(
                f"--keys: '{k}' = {x0} must start > 0: tune keeps a key's sign through a log parametrisation"
            )
        out.append(Param(k, x0))
    return out


def evaluate(camp: Campaign, values: dict, ids, g: int = 0) -> np.ndarray:
    """Success (bool per row) of scenarios ``ids`` of grid point ``g`` with
    ``values`` (key -> number) in place of the scenario's."""
    from .program import run_scenarios

    out, _ = run_scenarios(camp, g, ids, values)
    return np.asarray(out["success"], bool)


@dataclasses.dataclass
class TuneResult:
    keys: list[str]
    start: dict  # key -> value before
    best: dict  # key -> value kept (the step of best smoothed training success)
    best_step: int
    steps: list[int]  # steps evaluated (0 = the start)
    values: list[dict]  # key -> value at each step
    train: list[float]  # training success at each step's values
    smooth: list[float]  # smoothed training objective (centre and 2P pairs) at each step
    held_steps: list[int]
    held: list[float]  # held-out success at those steps
    n_train: int
    n_holdout: int
    interrupted: bool
    seconds: float
    before: np.ndarray | None = None  # held-out success per row, start values
    after: np.ndarray | None = None  # held-out success per row, best values
    settings: dict = dataclasses.field(default_factory=dict)

    def comparison(self) -> dict | None:
        """Before/after on the held-out rows: counts, Wilson intervals, McNemar."""
        if self.before is None or self.after is None:
            return None
        a, b = self.before, self.after
        n = len(a)
        lost = int(np.sum(a & ~b))
        gained = int(np.sum(~a & b))
        return {
            "n": n,
            "before": int(a.sum()),
            "after": int(b.sum()),
            "before_ci": wilson(int(a.sum()), n),
            "after_ci": wilson(int(b.sum()), n),
            "gained": gained,
            "lost": lost,
            "p": mcnemar_p(lost, gained),
        }


def _values(params, z) -> dict:
    return {p.key: p.to_x(float(zi)) for p, zi in zip(params, z, strict=True)}


def tune(
    camp: Campaign,
    keys,
    steps: int = 20,
    train: int = 200,
    holdout: int | None = None,
    pairs: int = 8,
    sigma: float = 0.2,
    lr: float = 0.1,
    eval_every: int = 5,
    grid: int = 0,
    seed: int = 0,
    progress=None,
) -> TuneResult:
    """Tune ``keys`` of grid point ``grid`` to maximise training success.

    ``steps`` optax-adam steps of the antithetic ES estimate (``pairs``
    direction pairs of scale ``sigma`` in z) on ``train`` scenarios; the
    held-out rows 0 .. ``holdout``−1 (default: the campaign's scenarios, at
    most 1000) are evaluated every ``eval_every`` steps, and before and after
    for the comparison. ``progress(line)`` receives one line per step.
    Ctrl-C returns what was reached (``interrupted``), best values kept.
    """
    import optax

    params = check_keys(camp, list(keys), grid)
    if holdout is None:
        holdout = min(camp.scenarios, 1000)
    say = progress or (lambda line: None)
    t0 = time.perf_counter()
    ids_train = TRAIN_ROW0 + np.arange(train)
    ids_held = np.arange(holdout)
    rng = np.random.default_rng([camp.seed, grid, seed, 13])
    z = np.array([p.to_z(p.x0) for p in params])
    opt = optax.adam(lr)
    state = opt.init(z)
    res = TuneResult(
        keys=[p.key for p in params],
        start={p.key: p.x0 for p in params},
        best={p.key: p.x0 for p in params},
        best_step=0,
        steps=[],
        values=[],
        train=[],
        smooth=[],
        held_steps=[],
        held=[],
        n_train=train,
        n_holdout=holdout,
        interrupted=False,
        seconds=0.0,
        settings=dict(steps=steps, train=train, holdout=holdout, pairs=pairs, sigma=sigma, lr=lr, seed=seed),
    )
    best = -1.0
    held_rows = {}  # step -> held-out success per row

    def F(zz):
        return float(evaluate(camp, _values(params, zz), ids_train, grid).mean())

    try:
        for t in range(steps + 1):
            v = dict(res.start) if t == 0 else _values(params, z)  # step 0: exactly the campaign's
            f = F(z)
            # The pairs around z: the search gradient, and with the centre the
            # estimate of the smoothed objective E[F(z + σε)] that selects the
            # kept step (the centre alone, a step function on a fixed training
            # set, picks its luckiest jag: on 200 scenarios it kept step 4 of
            # 20, held-out 98.4%, where the last step held 99.3%).
            eps = rng.standard_normal((pairs, len(params)))
            fp = np.array([F(z + sigma * e) for e in eps])
            fm = np.array([F(z - sigma * e) for e in eps])
            smooth = float((f + fp.sum() + fm.sum()) / (1 + 2 * pairs))
            res.steps.append(t)
            res.values.append(v)
            res.train.append(f)
            res.smooth.append(smooth)
            if smooth > best:
                best, res.best, res.best_step = smooth, v, t
            held = ""
            if holdout and (t % eval_every == 0 or t == steps):
                h = evaluate(camp, v, ids_held, grid)
                held_rows[t] = h
                res.held_steps.append(t)
                res.held.append(float(h.mean()))
                held = f", held-out {100 * h.mean():.1f}%"
            shown = ", ".join(f"{k.rsplit('.', 1)[-1]} {x:.4g}" for k, x in v.items())
            say(
                f"step {t}/{steps}: train {100 * f:.1f}%, smoothed {100 * smooth:.1f}% "
                f"(best {100 * best:.1f}% at step {res.best_step}){held}, "
                f"{time.perf_counter() - t0:.0f} s: {shown}"
            )
            if t == steps:
                break
            grad = ((fp - fm)[:, None] * eps).sum(0) / (2.0 * sigma * pairs)
            upd, state = opt.update(-grad, state, z)
            z = np.asarray(optax.apply_updates(z, upd))
    except KeyboardInterrupt:
        res.interrupted = True
    if holdout and not res.interrupted:
        res.before = held_rows[0]
        after = held_rows.get(res.best_step)
        try:
            res.after = evaluate(camp, res.best, ids_held, grid) if after is None else after
        except KeyboardInterrupt:  # the best values are known: keep them, skip the comparison
            res.interrupted, res.before = True, None
    res.seconds = time.perf_counter() - t0
    return res


def comparison_table(res: TuneResult) -> str:
    c = res.comparison()
    if c is None:
        return "held-out comparison: not run (interrupted)"
    lo0, hi0 = c["before_ci"]
    lo1, hi1 = c["after_ci"]
    return "\n".join(
        [
            f"held-out: {c['n']} scenarios (campaign rows 0..{c['n'] - 1}), never seen by the optimiser",
            f"  {'':8} {'success':>9} {'rate':>7}  95% Wilson",
            f"  {'before':8} {c['before']:>9} {100 * c['before'] / c['n']:>6.1f}%  "
            f"[{100 * lo0:.1f}, {100 * hi0:.1f}]",
            f"  {'after':8} {c['after']:>9} {100 * c['after'] / c['n']:>6.1f}%  "
            f"[{100 * lo1:.1f}, {100 * hi1:.1f}]",
            f"  paired: {c['gained']} scenarios gained, {c['lost']} lost; McNemar exact p = {c['p']:.3g}",
        ]
    )


def values_table(res: TuneResult) -> str:
    w = max(len(k) for k in res.keys)
    lines = [f"  {'key':{w}} {'before':>11} {'after':>11}"]
    for k in res.keys:
        lines.append(f"  {k:{w}} {res.start[k]:>11.5g} {res.best[k]:>11.5g}")
    return "\n".join(lines)


def tuned_scenario(camp: Campaign, res: TuneResult, g: int = 0) -> dict:
    """The grid point's scenario sections with the kept values: a scenario
    file, or a campaign's ``scenario:`` mapping. Only the keys that differ
    from the built-in default are written."""
    from .campaign import scenario_to_dict
    from .config import validate_scenario
    from .scenario import Scenario

    s = camp.grid()[g].scenario
    for k, x in res.best.items():
        s = set_value(s, k, float(x))
    validate_scenario(s)
    full, dflt = scenario_to_dict(s), scenario_to_dict(Scenario())

    def diff(a, b):
        out = {}
        for k, v in a.items():
            if isinstance(v, dict):
                d = diff(v, b[k])
                if d:
                    out[k] = d
            elif v != b[k]:
                out[k] = v
        return out

    return diff(full, dflt)


def write_yaml(path, camp: Campaign, res: TuneResult, command: str, g: int = 0) -> Path:
    import os

    import yaml

    body = yaml.safe_dump(tuned_scenario(camp, res, g), sort_keys=False, default_flow_style=False)
    head = [
        f"# Tuned by: {command}",
        f"# Campaign '{camp.name}' (seed {camp.seed}), grid point {g}; {res.n_train} training scenarios,",
        f"# best training success at step {res.best_step} of {len(res.steps) - 1}"
        + (" (interrupted)" if res.interrupted else "")
        + ".",
    ]
    head += ["# " + line for line in values_table(res).splitlines()]
    head += ["# " + line for line in comparison_table(res).splitlines()]
    head.append("# Use it as a scenario file, or as the mapping under a campaign's 'scenario:'.")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    tmp.write_text("\n".join(head) + "\n" + body)
    os.replace(tmp, path)
    return path


def plot_tune(res: TuneResult, path) -> Path:
    """``tune.png``: training and held-out success against the step, and the
    tuned values relative to their start."""
    import matplotlib
    import matplotlib.ticker

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (a1, a2) = plt.subplots(2, 1, figsize=(7.5, 6.5), sharex=True, height_ratios=(3, 2))
    ci = np.array([wilson(round(f * res.n_train), res.n_train) for f in res.train]).T
    a1.fill_between(res.steps, 100 * ci[0], 100 * ci[1], color="C0", alpha=0.15, lw=0)
    a1.plot(
        res.steps,
        100 * np.asarray(res.train),
        "o-",
        color="C0",
        ms=3,
        label=f"training ({res.n_train} scenarios)",
    )
    a1.plot(
        res.steps,
        100 * np.asarray(res.smooth),
        "--",
        color="C0",
        lw=1,
        label="training, smoothed (centre and its ES pairs): selects the kept step",
    )
    if res.held:
        hl = [wilson(round(f * res.n_holdout), res.n_holdout) for f in res.held]
        err = 100 * np.abs(np.array(hl).T - np.asarray(res.held))
        a1.errorbar(
            res.held_steps,
            100 * np.asarray(res.held),
            yerr=err,
            fmt="s-",
            color="C3",
            ms=4,
            capsize=3,
            label=f"held-out ({res.n_holdout} scenarios, 95% Wilson)",
        )
    a1.axvline(res.best_step, color="0.5", ls=":", lw=1, label=f"kept: step {res.best_step}")
    a1.set_ylabel("capture success, %")
    a1.legend(loc="lower right", fontsize=8)
    a1.grid(alpha=0.3)
    a1.set_title("jaxplan tune: antithetic ES + adam, common random numbers", fontsize=10)
    for k in res.keys:
        a2.plot(res.steps, [v[k] / res.start[k] for v in res.values], label=k.replace("planner.", ""))
    a2.set_yscale("log")
    a2.yaxis.set_major_formatter(matplotlib.ticker.FormatStrFormatter("%.2g"))
    a2.yaxis.set_minor_formatter(matplotlib.ticker.FormatStrFormatter("%.2g"))
    a2.xaxis.set_major_locator(matplotlib.ticker.MaxNLocator(integer=True))
    a2.set_ylabel("value / start")
    a2.set_xlabel("step")
    a2.legend(fontsize=7, ncol=2)
    a2.grid(alpha=0.3, which="both")
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _stderr_line(line: str) -> None:
    print(line, file=sys.stderr, flush=True)
