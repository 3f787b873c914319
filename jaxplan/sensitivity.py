"""``jaxplan sensitivity``: derivatives of a campaign's continuous metrics
with respect to design parameters, by forward-mode AD (``jax.jacfwd``)
through the dispersions, the target's tumble, the station choice, the
adaptive LQR/APF guidance and the checks.

Per scenario (the campaign's rows 0 .. n−1, drawn exactly as ``sweep``
draws them), four metrics:

- ``delta_v``: the guidance's Δv to the arrival, m/s (the planner's own
  ``delta_v``);
- ``t_arrival``: the arrival time, s, with the crossing of the arrival test
  interpolated between guidance steps: φ = max(‖r − r_d‖/tol_r, ‖v‖/tol_v)
  − 1 goes from ≥ 0 to < 0 between rows i−1 and i, and
  t = (i − 1 + φ_{i−1}/(φ_{i−1} − φ_i)) dt. The planner's ``t_arrival`` is
  the first row, up to one step later; as a first-hitting time on the grid
  its derivative is zero, which would say nothing;
- ``keep_out``: the smallest keep-out margin h over the horizon, −
  (the planner's ``min_keep_out_h``; < 0 is a collision);
- ``fov``: the smallest field-of-view margin up to the capture instant, deg
  (the planner's ``fov_margin_deg``).

The campaign metric is the mean over scenarios (``t_arrival`` over those
that arrive); its derivative is the mean of the per-scenario derivatives,
given with a 95% Student-t interval across scenarios, and as a normalised
elasticity (θ / m̄) dm̄/dθ. A parameter that holds a vector or a matrix
(``guidance.station``) is differentiated along its own direction: with
respect to its norm, so ``guidance.station`` gives d/d(station distance).

Where a metric is not differentiable:

- every metric here is a piecewise-smooth function of the parameters on
  the fixed time grid: the derivative reported is that of the smooth piece
  the nominal values lie on (pathwise). The pieces change where a thrust
  component enters or leaves saturation at some step (``clip``: the
  derivative is that of the side the nominal step lies on), where the
  binding constraint of a minimum (the row of the smallest margin) or of
  the arrival test (position or speed) changes, and where the discrete
  choices change: the station in ``facing`` mode (an arg-max over
  directions), the capture instant (an arg-min over the window) and the
  arrival row. Those are held at their nominal values (piecewise constant,
  zero derivative);
- ``delta_v`` sums |u| over the steps before the arrival row, so it jumps
  by one step's |u| dt where the arrival row moves; the pathwise derivative
  leaves those jumps out. The finite-difference test uses steps that cross
  none of them;
- the NOISBPP arg-min plays no part: none of these metrics depends on the
  arm's plan (``jaxplan tune`` optimises through it instead).
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from . import dispersions as disp
from . import planner
from .campaign import Campaign
from .scenario import get_value, plan_params, plan_static, scenario_values
from .stats import _beta_quantile
from .tune import TuneError, _why_not

__all__ = ["METRICS", "check_wrt", "metrics", "campaign_metric", "sensitivity", "Sensitivity"]

METRICS = {
    "delta_v": ("mean delta-v", "m/s"),
    "t_arrival": ("mean arrival time", "s"),
    "keep_out": ("smallest keep-out margin", "-"),
    "fov": ("smallest FoV margin", "deg"),
}


def check_wrt(camp: Campaign, keys, g: int = 0) -> list[str]:
    """The keys, or ``TuneError`` naming the first that has no derivative."""
    if not keys:
        raise TuneError("--wrt: name at least one scenario key, e.g. guidance.k_p")
    if len(set(keys)) != len(keys):
        raise TuneError(f"--wrt: '{next(k for k in keys if keys.count(k) > 1)}' is named twice")
    s = camp.grid()[g].scenario
    for k in keys:
        why = _why_not(camp, s, k, "--wrt")
        if why:
            raise TuneError(why)
        v = np.asarray(get_value(s, k), float)
        if not np.linalg.norm(v) > 0:
            raise TuneError(
                f"--wrt: '{k}' = {get_value(s, k)!r} is zero: it has no scale to differentiate along"
            )
    return list(keys)


def _metrics_one(s, static, base: dict, keys, theta, seed, dispersions, g, sid):
    """The four metrics of scenario ``sid`` with parameter values ``theta``
    (a scalar per key: the value, or the norm of a vector key)."""
    v = dict(base)
    for i, key in enumerate(keys):  # never a dispersed key (check_wrt)
        x0 = base[key]
        v[key] = theta[i] if x0.ndim == 0 else x0 * (theta[i] / jnp.linalg.norm(x0))
    v, _, _ = disp.scenario_draws(seed, dispersions, v, g, sid)
    p = plan_params(s, v)
    b_min, b_max = planner.branch_limits(p)
    p_b = p._replace(arm=p.arm._replace(q_min=b_min, q_max=b_max))
    tl = planner.timeline(p_b, static)
    gp, gres = p.guidance._replace(station=tl.station), tl.gres
    # Arrival, interpolated between the rows either side of the crossing.
    x = gres.x
    phi = (
        jnp.maximum(
            jnp.linalg.norm(x[:, :3] - gp.station[None], axis=1) / gp.tol_r,
            jnp.linalg.norm(x[:, 3:], axis=1) / gp.tol_v,
        )
        - 1.0
    )
    i = jnp.clip(gres.i_arrival, 1, x.shape[0] - 1)
    a, b = phi[i - 1], phi[i]
    frac = a / jnp.where(a - b > 0, a - b, 1.0)
    t_arr = jnp.where(gres.arrived & (gres.i_arrival >= 1), (i - 1 + frac) * gp.dt, jnp.nan)
    # The capture instant (an arg-min over the window): held, no derivative.
    cap = planner.capture_state(jax.lax.stop_gradient(p_b), static, jax.lax.stop_gradient(tl))
    from . import los

    fov_all = jax.vmap(lambda r: los.fov_margin(los.los_frame(r), r, p.target_radius, p.fov))(x[:, :3])
    fov = jnp.min(jnp.where(jnp.arange(x.shape[0]) <= cap.i_f, fov_all, jnp.inf))
    return jnp.stack([gres.delta_v, t_arr, gres.min_keep_out_h, jnp.rad2deg(fov)])


@dataclasses.dataclass
class _Prog:
    value: object  # (theta, ids) -> (n, 4)
    jac: object  # (theta, ids) -> (n, 4), (n, 4, k)


_PROGS: dict = {}


def _programs(camp: Campaign, keys, g: int):
    sig = (id(camp), tuple(keys), g)
    hit = _PROGS.get(sig)
    if hit is not None and hit[0] is camp:  # the entry holds camp: its id is not reused meanwhile
        return hit[1]
    s = camp.grid()[g].scenario
    from .program import shared_gain

    static = shared_gain(plan_static(s), camp)  # the campaign program's gain table
    base = {k: jnp.asarray(v) for k, v in scenario_values(s).items()}
    dispersions = dict(camp.dispersions)

    def one(theta, sid):
        return _metrics_one(
            s, static, base, keys, theta, camp.seed, dispersions, jnp.asarray(g, jnp.int32), sid
        )

    def both(theta, sid):
        return one(theta, sid), jax.jacfwd(one)(theta, sid)

    prog = _Prog(jax.jit(jax.vmap(one, in_axes=(None, 0))), jax.jit(jax.vmap(both, in_axes=(None, 0))))
    _PROGS[sig] = (camp, prog)
    return prog


def nominal(camp: Campaign, keys, g: int = 0) -> np.ndarray:
    """θ at the scenario's values: each key's value, or its norm."""
    s = camp.grid()[g].scenario
    return np.array([float(np.linalg.norm(np.asarray(get_value(s, k), float))) for k in keys])


def _batches(camp, n):
    B = camp.batch
    for i0 in range(0, n, B):
        part = np.arange(i0, min(n, i0 + B))
        pad = np.concatenate([part, np.full(B - len(part), part[-1])])
        yield len(part), jnp.asarray(pad, jnp.int32)


def metrics(camp: Campaign, keys, n: int, theta=None, g: int = 0, jacobian: bool = False):
    """Per-scenario metrics (n, 4) of rows 0 .. n−1 at ``theta`` (default:
    nominal); with ``jacobian`` also their derivatives (n, 4, len(keys))."""
    prog = _programs(camp, tuple(keys), g)
    th = jnp.asarray(nominal(camp, keys, g) if theta is None else theta, jnp.float64)
    vals, jacs = [], []
    for m, ids in _batches(camp, n):
        if jacobian:
            v, j = prog.jac(th, ids)
            jacs.append(np.asarray(j)[:m])
        else:
            v = prog.value(th, ids)
        vals.append(np.asarray(v)[:m])
    v = np.concatenate(vals)
    return (v, np.concatenate(jacs)) if jacobian else v


def campaign_metric(values: np.ndarray) -> np.ndarray:
    """The campaign's four metrics from per-scenario ones: the mean over
    scenarios (``t_arrival`` over the arrived)."""
    return np.array([np.nanmean(values[:, j]) for j in range(values.shape[1])])


def t_quantile(df: int, level: float = 0.975) -> float:
    """Student-t quantile (two-sided intervals), from the regularised
    incomplete beta: P(|T| > t) = I_{ν/(ν+t²)}(ν/2, 1/2)."""
    x = _beta_quantile(df / 2.0, 0.5, 2.0 * (1.0 - level))
    return math.sqrt(df * (1.0 - x) / x)


@dataclasses.dataclass
class Sensitivity:
    keys: list[str]
    theta: np.ndarray  # (k,) nominal values (norms for vector keys)
    n: int
    value: np.ndarray  # (4,) campaign metric
    deriv: np.ndarray  # (4, k) mean derivative
    half: np.ndarray  # (4, k) 95% half-width across scenarios
    count: np.ndarray  # (4,) scenarios in each mean
    per_scenario: np.ndarray  # (n, 4, k)

    def elasticity(self):
        """(θ / m̄) dm̄/dθ and its half-width, (4, k)."""
        scale = self.theta[None, :] / np.where(self.value[:, None] != 0, self.value[:, None], np.nan)
        return self.deriv * scale, np.abs(self.half * scale)


def sensitivity(camp: Campaign, keys, n: int | None = None, g: int = 0) -> Sensitivity:
    keys = check_wrt(camp, list(keys), g)
    if n is None:
        n = min(camp.scenarios, 200)
    vals, jac = metrics(camp, keys, n, g=g, jacobian=True)
    ok = np.isfinite(vals)
    count = ok.sum(0)
    d = np.where(ok[:, :, None], jac, np.nan)
    mean = np.nanmean(d, axis=0)
    sd = np.nanstd(d, axis=0, ddof=1) if n > 1 else np.zeros_like(mean)
    tq = np.array([t_quantile(max(int(c) - 1, 1)) for c in count])
    half = tq[:, None] * sd / np.sqrt(np.maximum(count, 1))[:, None]
    return Sensitivity(keys, nominal(camp, keys, g), n, campaign_metric(vals), mean, half, count, jac)


def _label(key, camp, g=0):
    v = get_value(camp.grid()[g].scenario, key)
    return f"|{key}|" if np.ndim(v) else key


def table(res: Sensitivity, camp: Campaign, g: int = 0) -> str:
    el, el_h = res.elasticity()
    w = max(len(_label(k, camp, g)) for k in res.keys)
    lines = [
        f"sensitivity of campaign '{camp.name}' (seed {camp.seed}, grid point {g}), rows 0..{res.n - 1}: "
        "mean over scenarios, 95% t-interval",
        f"  {'parameter':{w}} {'value':>10}  {'metric':26} {'metric value':>13} {'d metric/d parameter':>31}"
        f" {'elasticity':>18}",
    ]
    for j, (name, unit) in enumerate(METRICS.values()):
        for i, k in enumerate(res.keys):
            lines.append(
                f"  {_label(k, camp, g):{w}} {res.theta[i]:>10.4g}  {name + ' (' + unit + ')':26} "
                f"{res.value[j]:>13.5g} {res.deriv[j, i]:>+15.5g} ± {res.half[j, i]:<13.3g}"
                f" {el[j, i]:>+9.3g} ± {el_h[j, i]:<7.2g}"
            )
        lines.append(f"  ({int(res.count[j])} scenarios)" if res.count[j] != res.n else "")
    return "\n".join(x for x in lines if x != "")


def plot(res: Sensitivity, camp: Campaign, path, g: int = 0) -> Path:
    """``sensitivity.png``: a tornado plot per metric of the normalised
    elasticities, with their 95% intervals, largest on top."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    el, el_h = res.elasticity()
    k = len(res.keys)
    fig, axes = plt.subplots(2, 2, figsize=(10, 2.0 + 0.9 * max(k, 2)), squeeze=False)
    for ax, (j, (name, unit)) in zip(axes.ravel(), enumerate(METRICS.values()), strict=True):
        order = np.argsort(np.abs(np.nan_to_num(el[j])))
        y = np.arange(k)
        e = el[j][order]
        ax.barh(y, e, xerr=el_h[j][order], color=np.where(e >= 0, "C3", "C0"), capsize=3, height=0.6)
        ax.set_yticks(y, [_label(res.keys[i], camp, g) for i in order], fontsize=8)
        ax.axvline(0, color="k", lw=0.8)
        ax.set_title(f"{name} = {res.value[j]:.4g} {unit}", fontsize=9)
        ax.grid(alpha=0.3, axis="x")
        ax.set_xlabel("elasticity (θ/m) dm/dθ", fontsize=8)
    fig.suptitle(
        f"jaxplan sensitivity: campaign '{camp.name}', {res.n} scenarios "
        "(red: the metric rises with the parameter)",
        fontsize=10,
    )
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
