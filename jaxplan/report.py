"""``jaxplan report``: the summary table, the demonstrated reliability, the
comparison of two results files, and the campaign figures.

Statistics (no scipy at run time; the tests check each against scipy):

- the success interval is Wilson's (``store.wilson``);
- "P(serious failure) <= x with 95% confidence" is the one-sided
  Clopper-Pearson (exact binomial) upper bound on the serious-failure rate,
  x solving I_x(k+1, n-k) = confidence (the regularised incomplete beta);
  k = 0 gives 1 - (1-c)^(1/n), k = n gives 1;
- the scenarios needed to demonstrate a target rate assume that the observed
  rate k/n holds: the smallest N whose bound, with k/n*N failures (a real
  number, through the beta function), is at most the target; none if the
  observed rate is not below the target;
- failure drivers: every dispersed value and the physical quantities derived
  from them (tumble rate, spin axis to orbit normal, start distance, the
  grasp point's angle from the station at the start) cut into quantile bins;
  the failure rate per bin with its Wilson interval; the association scored
  by the likelihood-ratio G statistic of the 2 x bins table (outcome x bin)
  and ranked by its permutation p-value, then by G (the outcomes shuffled 999
  times with a fixed seed: p = (1 + #{G_perm >= G}) / 1000, so 0.001 is the
  smallest);
- ``--compare``: the difference in success rate, B - A, with Newcombe's
  hybrid score interval (method 10, for independent samples; conservative
  for paired ones), and when both files ran the same scenarios (same seed,
  scenario count, dispersions and grid size, so row i is the same random
  scenario in both) McNemar's exact test on the discordant pairs.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import yaml

from . import planner, stopping
from .stats import mcnemar_p, scenarios_to_demonstrate, serious_upper_bound, wilson
from .store import ResultsError, grid_values, load, open_results

__all__ = [
    "summary_table",
    "plot_report",
    "serious_upper_bound",
    "scenarios_to_demonstrate",
    "reliability_table",
    "compare",
    "compare_table",
    "quantities",
    "drivers",
    "drivers_table",
]


def _read(path):
    with open_results(path) as f:
        try:
            sm = {
                k: f["summary"][k][...]
                for k in ("n_done", "success_rate", "success_ci_low", "success_ci_high")
            }
            sm["serious_rate"] = f["summary"]["serious_rate"][...]
            sm["minor_rate"] = f["summary"]["minor_rate"][...]
            sm["count"] = {m: f["summary"]["count"][m][...] for m in planner.FAILURE_MODES}
            if "stop_reason" in f["summary"]:  # a campaign with a stopping rule
                sm["stop_reason"] = f["summary"]["stop_reason"][...]
                sm["stop_n"] = f["summary"]["stop_n"][...]
            grid = grid_values(f)
            sc = f["scenarios"]
            rows = {
                k: sc[k][...] for k in ("grid_index", "done", "success", "delta_v", "t_capture", "t_arrival")
            }
            total = len(rows["done"])
        except KeyError as e:
            raise ResultsError(f"{path}: damaged results file (missing {e})") from None
    return sm, grid, rows, total


def _label(grid, g):
    if not grid:
        return "all"
    return ", ".join(f"{_short(k)}={_fmt(v[g], k)}" for k, v in grid.items())


def _short(k: str) -> str:
    """A swept key's label: its last part (``k_p``), or for a knowledge
    parameter the key it is the error of (``omega0.std``)."""
    parts = k.split(".")
    return ".".join(parts[-2:]) if parts[0] == "knowledge" else parts[-1]


def _fmt(v, key: str = ""):
    v = v.item() if hasattr(v, "item") and np.ndim(v) == 0 else v
    if key == "replan.every" and isinstance(v, float) and np.isnan(v):
        return "none"  # stored as NaN: one plan at t_start
    if isinstance(v, np.ndarray):  # a swept vector parameter (a knowledge std per axis)
        return "[" + ",".join(f"{x:g}" for x in np.ravel(v)) + "]"
    return f"{v:g}" if isinstance(v, float) else str(v)


def summary_table(path) -> str:
    """One line per grid point: success rate with its 95% Wilson interval,
    serious and minor rates, and the count of every failure mode."""
    sm, grid, rows, total = _read(path)
    G = len(sm["n_done"])
    modes = [m for m in planner.FAILURE_MODES if sm["count"][m].sum() > 0]
    stops = "stop_reason" in sm
    head = (
        ["grid point", "done", "success [95% CI]", "serious", "minor"]
        + modes
        + (["stopped"] if stops else [])
    )
    lines = []
    for g in range(G):
        n = int(sm["n_done"][g])
        if n:
            lo, hi = 100 * sm["success_ci_low"][g], 100 * sm["success_ci_high"][g]
            sr = f"{100 * sm['success_rate'][g]:5.1f}% [{lo:.1f}, {hi:.1f}]"
            ser, mi = f"{100 * sm['serious_rate'][g]:.1f}%", f"{100 * sm['minor_rate'][g]:.1f}%"
        else:
            sr, ser, mi = "-", "-", "-"
        row = [_label(grid, g), str(n), sr, ser, mi] + [str(int(sm["count"][m][g])) for m in modes]
        if stops:
            why = int(sm["stop_reason"][g])
            row.append(stopping.REASONS[why] + (f" at {int(sm['stop_n'][g])}" if why else ""))
        lines.append(row)
    widths = [max(len(r[i]) for r in [head] + lines) for i in range(len(head))]
    out = ["  ".join(h.ljust(w) for h, w in zip(head, widths, strict=True))]
    out += ["  ".join(c.ljust(w) for c, w in zip(r, widths, strict=True)) for r in lines]
    n_done = int(rows["done"].sum())
    running = (sm["stop_reason"] == 0).any() if stops else n_done < total
    of = "at most " if stops else ""
    out.append(f"{n_done} of {of}{total} scenarios done" + (" (resume with --resume)" if running else ""))
    return "\n".join(out)


def reliability_table(path, target: float = 0.01, confidence: float = 0.95) -> str:
    """One line per grid point: the demonstrated bound on the serious-failure
    probability, and how many more scenarios would demonstrate ``target``."""
    sm, grid, _, _ = _read(path)
    c = f"{100 * confidence:g}%"
    head = ["grid point", "done", "serious", f"P(serious failure) <= ({c} conf.)", f"to show <= {target:.3g}"]
    lines = []
    for g in range(len(sm["n_done"])):
        n = int(sm["n_done"][g])
        k = int(round(float(sm["serious_rate"][g]) * n)) if n else 0
        u = serious_upper_bound(k, n, confidence)
        need = scenarios_to_demonstrate(k, n, target, confidence)
        if need is None:
            more = "not at the observed rate"
        elif need <= n:
            more = "shown"
        else:
            more = f"{need - n} more scenarios"
        lines.append([_label(grid, g), str(n), str(k), f"{u:.4g}", more])
    widths = [max(len(r[i]) for r in [head] + lines) for i in range(len(head))]
    out = ["  ".join(h.ljust(w) for h, w in zip(head, widths, strict=True)).rstrip()]
    out += ["  ".join(x.ljust(w) for x, w in zip(r, widths, strict=True)).rstrip() for r in lines]
    return "\n".join(out)


def _rows_of(path):
    with open_results(path) as f:
        try:
            sc = f["scenarios"]
            rows = {k: sc[k][...] for k in ("grid_index", "done", "success")}
            cfg = yaml.safe_load(f.attrs["config"])
            grid = grid_values(f)
        except KeyError as e:
            raise ResultsError(f"{path}: damaged results file (missing {e})") from None
    return rows, cfg, grid


def compare(a, b) -> list[dict]:
    """Per grid point, file B against file A: ``n_a, k_a, n_b, k_b`` (done,
    successes), ``diff`` (B - A success rate) with ``diff_low/diff_high``
    (Newcombe, 95%), ``paired`` and, when paired, the discordant counts
    ``a_only`` (A succeeded, B failed), ``b_only`` and McNemar's ``p``."""
    ra, ca, _ = _rows_of(a)
    rb, cb, _ = _rows_of(b)
    G = int(ra["grid_index"].max()) + 1 if len(ra["grid_index"]) else 0
    Gb = int(rb["grid_index"].max()) + 1 if len(rb["grid_index"]) else 0
    if G != Gb:
        raise ResultsError(f"{b}: {Gb} grid point(s), {a} has {G}; compare files of the same grid size")
    same = {k: ca.get(k) == cb.get(k) for k in ("seed", "scenarios", "dispersions")}
    paired = all(same.values())
    out = []
    for g in range(G):
        ma, mb = ra["grid_index"] == g, rb["grid_index"] == g
        da, db = ma & ra["done"].astype(bool), mb & rb["done"].astype(bool)
        sa, sb = ra["success"].astype(bool), rb["success"].astype(bool)
        n_a, k_a, n_b, k_b = int(da.sum()), int((da & sa).sum()), int(db.sum()), int((db & sb).sum())
        pa, pb = k_a / max(n_a, 1), k_b / max(n_b, 1)
        (la,), (ua,) = (np.atleast_1d(x) for x in wilson(k_a, n_a))
        (lb,), (ub,) = (np.atleast_1d(x) for x in wilson(k_b, n_b))
        d = pb - pa
        r = {"grid": g, "n_a": n_a, "k_a": k_a, "n_b": n_b, "k_b": k_b, "diff": d, "paired": paired}
        r["diff_low"] = d - math.sqrt((pb - lb) ** 2 + (ua - pa) ** 2)
        r["diff_high"] = d + math.sqrt((ub - pb) ** 2 + (pa - la) ** 2)
        if paired:
            both = da & db  # the rows done in both files: the same scenarios
            r["a_only"] = int((both & sa & ~sb).sum())
            r["b_only"] = int((both & ~sa & sb).sum())
            r["p"] = mcnemar_p(r["a_only"], r["b_only"])
        out.append(r)
    return out


def compare_table(a, b) -> str:
    """``compare`` as printed by ``jaxplan report A --compare B``."""
    res = compare(a, b)
    _, _, grid = _rows_of(a)
    paired = res[0]["paired"] if res else False
    lines = [
        f"B = {b} against A = {a}: "
        + ("paired (same seed, scenarios and dispersions): McNemar's exact test" if paired else "not paired")
    ]
    head = ["grid point", "A success", "B success", "B - A [95% CI]"] + (
        ["A only", "B only", "McNemar p"] if paired else []
    )
    rows = []
    for r in res:
        row = [
            _label(grid, r["grid"]),
            f"{r['k_a']}/{r['n_a']}",
            f"{r['k_b']}/{r['n_b']}",
            f"{100 * r['diff']:+.1f}% [{100 * r['diff_low']:+.1f}, {100 * r['diff_high']:+.1f}]",
        ]
        if paired:
            row += [str(r["a_only"]), str(r["b_only"]), f"{r['p']:.3g}"]
        rows.append(row)
    widths = [max(len(x[i]) for x in [head] + rows) for i in range(len(head))]
    lines.append("  ".join(h.ljust(w) for h, w in zip(head, widths, strict=True)).rstrip())
    lines += ["  ".join(x.ljust(w) for x, w in zip(r, widths, strict=True)).rstrip() for r in rows]
    return "\n".join(lines)


# --------------------------------------------------------------- drivers


def _rot(q):
    """Body -> LVLH rotation matrices A(q)^T of scalar-last quaternions (n, 4)."""
    q = q / np.linalg.norm(q, axis=1, keepdims=True)
    x, y, z, w = q.T
    return np.stack(
        [
            np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], -1),
            np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], -1),
            np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], -1),
        ],
        -2,
    )


def _cols(df, key) -> list[tuple[str, str]]:
    """(index label, column) of a dispersed vector or matrix key, in index
    order: ``params.chaser.r0[2]`` -> ("2", ...), ``params.target.inertia[1,2]``
    -> ("1,2", ...)."""
    found = []
    for c in df.columns:
        if c.startswith(f"params.{key}[") and c.endswith("]"):
            label = c[len(key) + 8 : -1]
            found.append((tuple(int(i) for i in label.split(",")), label, c))
    return [(label, c) for _, label, c in sorted(found)]


def _vec(df, key):
    cols = [c for _, c in _cols(df, key)]
    return df[cols].to_numpy(float) if cols else None


def estimate_errors(df, cfg) -> dict[str, np.ndarray]:
    """The norms of the first estimate's errors (``estimate/`` against
    ``params/``), one candidate driver per estimated key (SPEC §2.6)."""
    out = {}
    kn = cfg.get("knowledge", {})

    def pair(key):
        e = [c for c in df.columns if c.startswith(f"estimate.{key}")]
        return df[e].to_numpy(float), df[["params." + c[9:] for c in e]].to_numpy(float)

    if "target.q0" in kn:
        e, t = pair("target.q0")
        t = t / np.linalg.norm(t, axis=1, keepdims=True)
        dot = np.abs(np.einsum("ni,ni->n", e / np.linalg.norm(e, axis=1, keepdims=True), t))
        out["attitude estimate error (deg)"] = np.rad2deg(2 * np.arccos(np.clip(dot, 0, 1)))
    if "target.omega0" in kn:
        e, t = pair("target.omega0")
        out["rate estimate error (deg/s)"] = np.rad2deg(np.linalg.norm(e - t, axis=1))
    if "target.inertia" in kn:
        e, t = pair("target.inertia")
        rel = np.where(t != 0, e / np.where(t != 0, t, 1.0) - 1.0, 0.0)
        out["inertia estimate error (rel.)"] = np.linalg.norm(rel, axis=1)
    if "target.grasp_position" in kn:
        e, t = pair("target.grasp_position")
        out["fixture estimate error (m)"] = np.linalg.norm(e - t, axis=1)
    return out


def quantities(df) -> dict[str, np.ndarray]:
    """The candidate drivers of a results table (``jaxplan.load``): every
    dispersed value (vectors by component and norm; an attitude quaternion
    only through the angles below), every swept key, and the derived
    physical quantities, each one value per row."""
    cfg = yaml.safe_load(df.attrs["config"])
    disp = cfg.get("dispersions", {})
    out = {}
    for c in df.columns:
        if c.startswith("params.") and "[" not in c:
            out[c[7:]] = df[c].to_numpy(float)
        elif c.startswith("sweep."):  # a swept key can drive failures too
            v = df[c].to_numpy()
            if v.dtype.kind in "OUS":  # a swept choice: its index in the campaign's list
                choices = list((cfg.get("sweep") or {}).get(c[6:], [])) or sorted(set(v))
                v = np.array([choices.index(x) for x in v])
            out[c[6:]] = v.astype(float)
    for key in disp:
        cols = _cols(df, key)
        if cols and key != "target.q0":
            for label, c in cols:
                x = df[c].to_numpy(float)
                if np.ptp(x) > 0:  # a matrix's undispersed entries (inertia off-diagonals) drive nothing
                    out[f"{key}[{label}]"] = x
            out[f"|{key}|"] = np.linalg.norm(_vec(df, key), axis=1)
    out.update(estimate_errors(df, cfg))
    if "chaser.r0" in disp:
        out["start distance (m)"] = out.pop("|chaser.r0|")
    tgt, n = cfg["scenario"]["target"], len(df)
    w = _vec(df, "target.omega0")
    w = np.tile(np.asarray(tgt["omega0"], float), (n, 1)) if w is None else w
    q = _vec(df, "target.q0")
    q = np.tile(np.asarray(tgt["q0"], float), (n, 1)) if q is None else q
    R = _rot(q)  # body -> LVLH at the start
    if "target.omega0" in disp:
        out["tumble rate (deg/s)"] = np.rad2deg(out.pop("|target.omega0|"))
    if {"target.omega0", "target.q0"} & set(disp):
        w_l = np.einsum("nij,nj->ni", R, w)
        cosang = np.abs(w_l[:, 2]) / np.maximum(np.linalg.norm(w_l, axis=1), 1e-300)
        out["spin axis to orbit normal (deg)"] = np.rad2deg(np.arccos(np.clip(cosang, 0, 1)))
    if "target.q0" in disp:
        g = np.einsum("nij,j->ni", R, np.asarray(tgt["grasp_position"], float))
        st = df[["station[0]", "station[1]", "station[2]"]].to_numpy(float)
        c = np.einsum("ni,ni->n", g, st) / np.maximum(
            np.linalg.norm(g, axis=1) * np.linalg.norm(st, axis=1), 1e-300
        )
        out["grasp point from station at start (deg)"] = np.rad2deg(np.arccos(np.clip(c, -1, 1)))
    return out


def _bins(x, n_bins):
    """Quantile bin of every value (fewer bins where values repeat)."""
    edges = np.unique(np.quantile(x, np.linspace(0, 1, n_bins + 1)[1:-1]))
    return np.searchsorted(edges, x, side="right"), len(edges) + 1


def _g_stat(b, y, B):
    """G = 2 sum O ln(O/E) of the 2 x B table of outcome y against bin b
    (several outcome rows at once: y of shape (m, n))."""
    y = np.atleast_2d(y).astype(float)
    n_b = np.bincount(b, minlength=B).astype(float)
    k = np.stack([np.bincount(b, weights=r, minlength=B) for r in y])  # (m, B) failures per bin
    tot = k.sum(1, keepdims=True)
    n = n_b.sum()
    g = np.zeros(len(y))
    for obs, exp in ((k, tot * n_b / n), (n_b - k, (n - tot) * n_b / n)):
        with np.errstate(divide="ignore", invalid="ignore"):
            g += np.where(obs > 0, obs * np.log(obs / exp), 0.0).sum(1)
    return 2 * g


def drivers(df, outcome: str = "serious", n_bins: int = 5, n_perm: int = 999, seed: int = 0, alpha=0.05):
    """The candidate drivers of one outcome, strongest first (smallest
    permutation p, then largest G), as a DataFrame.

    ``outcome``: ``"serious"`` (any serious failure) or a failure mode's name.
    Columns: ``quantity``, ``G``, ``p`` (permutation), ``bins`` (the bin
    edges' medians), ``rate``, ``low``, ``high`` (failure rate per bin, 95%
    Wilson), ``n`` per bin, and ``significant``: p < alpha / m over the m
    quantities tested (Bonferroni, so that at most alpha of the campaigns
    where nothing drives the outcome report any driver). Rows not done are
    left out.
    """
    import pandas as pd

    d = df[df["done"]]
    if outcome == "serious":
        y = (d["failures"].to_numpy() & planner.SERIOUS) != 0
    elif outcome in planner.FAILURE_MODES:
        y = d[outcome].to_numpy(bool)
    else:
        raise ValueError(f"outcome must be 'serious' or a failure mode, not {outcome!r}")
    rng = np.random.default_rng(seed)
    perms = np.stack([rng.permutation(y) for _ in range(n_perm)]) if len(y) else np.zeros((0, 0))
    rows = []
    for name, x in quantities(d).items():
        ok = np.isfinite(x)
        if ok.sum() < 2 * n_bins or np.ptp(x[ok]) == 0:
            continue
        b, B = _bins(x[ok], n_bins)
        yy = y[ok]
        g = float(_g_stat(b, yy, B)[0])
        gp = np.concatenate([_g_stat(b, perms[i : i + 100][:, ok], B) for i in range(0, n_perm, 100)])
        p = (1 + int((gp >= g - 1e-9).sum())) / (n_perm + 1)
        n_b = np.bincount(b, minlength=B)
        k_b = np.bincount(b, weights=yy.astype(float), minlength=B)
        lo, hi = wilson(k_b, n_b)
        mid = [float(np.median(x[ok][b == i])) if n_b[i] else float("nan") for i in range(B)]
        rows.append(
            dict(quantity=name, G=g, p=p, bins=mid, rate=k_b / np.maximum(n_b, 1), low=lo, high=hi, n=n_b)
        )
    out = pd.DataFrame(rows, columns=["quantity", "G", "p", "bins", "rate", "low", "high", "n"])
    out["significant"] = out["p"] < alpha / max(len(out), 1)
    return out.sort_values(["p", "G", "quantity"], ascending=[True, False, True]).reset_index(drop=True)


def drivers_table(path, top: int = 5) -> str:
    """The strongest drivers of serious failure, and the strongest one of each
    serious failure mode that occurred."""
    df = load(path)
    if not quantities(df):
        return "failure drivers: nothing dispersed or swept"
    dr = drivers(df)
    lines = [
        "failure drivers of serious failure (G-test over quantile bins, permutation p,"
        f" * significant at 5% after Bonferroni over {len(dr)} quantities; the rate per bin, low to high):"
    ]
    for _, r in dr.head(top).iterrows():
        rates = " ".join(f"{100 * v:.0f}%" for v in r["rate"])
        star = "*" if r["significant"] else " "
        lines.append(f"  {r['quantity']:<42} G {r['G']:7.1f}  p {r['p']:.3f}{star} [{rates}]")
    for m, (_, serious) in planner.FAILURE_MODES.items():
        if serious and df.loc[df["done"], m].any():
            t = drivers(df, m).head(1)
            if len(t):
                r = t.iloc[0]
                star = ", significant" if r["significant"] else ""
                lines.append(
                    f"  {m}: most associated with {r['quantity']} (G {r['G']:.1f}, p {r['p']:.3f}{star})"
                )
    return "\n".join(lines)


def plot_drivers(results, outdir, top: int = 6) -> Path:
    """``drivers.png``: failure rate per quantile bin of the strongest drivers
    (``results``: a results file or its ``load`` table)."""
    from matplotlib.figure import Figure

    dr = drivers(results if hasattr(results, "attrs") else load(results)).head(top)
    k = max(len(dr), 1)
    cols = min(3, k)
    nrow = (k + cols - 1) // cols
    fig = Figure(figsize=(3.6 * cols, 2.9 * nrow))
    axs = np.atleast_1d(fig.subplots(nrow, cols)).ravel()
    for ax, (_, r) in zip(axs, dr.iterrows(), strict=False):
        x, y = np.asarray(r["bins"]), 100 * np.asarray(r["rate"])
        lo, hi = 100 * np.asarray(r["low"]), 100 * np.asarray(r["high"])
        ax.errorbar(x, y, yerr=[np.clip(y - lo, 0, None), np.clip(hi - y, 0, None)], fmt="o-", capsize=3)
        ax.set_title(f"{r['quantity']}\nG {r['G']:.1f}, p {r['p']:.3f}", fontsize=8)
        ax.set_xlabel("bin median", fontsize=7)
        ax.set_ylabel("serious failures (%)", fontsize=7)
        ax.set_ylim(bottom=0)
        ax.tick_params(labelsize=7)
        ax.grid(alpha=0.3)
    for ax in axs[len(dr) :]:
        ax.set_visible(False)
    fig.suptitle("Failure drivers: serious-failure rate per quantile bin, 95% Wilson", fontsize=9)
    fig.tight_layout()
    out = Path(outdir) / "drivers.png"
    fig.savefig(out, dpi=120)
    return out


def plot_report(path, outdir) -> list[Path]:
    """Write the campaign figures to ``outdir``; returns their paths.

    ``success_rate.png`` (heat map over a 2-key sweep, else rate with error
    bars), ``failure_modes.png`` (fraction of scenarios per mode and grid
    point), ``delta_v.png`` and ``duration.png`` (distributions per grid
    point), and ``drivers.png`` (``plot_drivers``) when values are dispersed.
    """
    from matplotlib.figure import Figure  # no pyplot state: any backend, inline in Jupyter

    sm, grid, rows, _ = _read(path)
    outdir = Path(outdir)
    outdir.mkdir(parents=True, exist_ok=True)
    G = len(sm["n_done"])
    keys = list(grid)
    paths = []
    rate = 100 * sm["success_rate"]
    lo, hi = 100 * sm["success_ci_low"], 100 * sm["success_ci_high"]

    # 1. Success rate over the grid.
    if len(keys) == 2:
        a, b = (np.unique(grid[k]) for k in keys)
        M = np.full((len(a), len(b)), np.nan)
        txt = [[""] * len(b) for _ in a]
        for g in range(G):
            i, j = int(np.searchsorted(a, grid[keys[0]][g])), int(np.searchsorted(b, grid[keys[1]][g]))
            M[i, j] = rate[g]
            if sm["n_done"][g]:
                txt[i][j] = f"{rate[g]:.0f}%\n[{lo[g]:.0f}, {hi[g]:.0f}]\nn={sm['n_done'][g]}"
        fig = Figure(figsize=(1.9 * len(b) + 2.5, 1.3 * len(a) + 1.8))
        ax = fig.subplots()
        im = ax.imshow(M, vmin=0, vmax=100, cmap="viridis", origin="lower", aspect="auto")
        for i in range(len(a)):
            for j in range(len(b)):
                ax.text(
                    j,
                    i,
                    txt[i][j],
                    ha="center",
                    va="center",
                    fontsize=8,
                    color="white" if not np.isfinite(M[i, j]) or M[i, j] < 60 else "black",
                )
        ax.set_xticks(range(len(b)), [_fmt(x) for x in b])
        ax.set_yticks(range(len(a)), [_fmt(x) for x in a])
        ax.set_xlabel(keys[1])
        ax.set_ylabel(keys[0])
        fig.colorbar(im, ax=ax, label="capture success rate (%)")
        ax.set_title("Success rate, 95% Wilson interval")
    else:
        fig = Figure(figsize=(max(4.0, 0.8 * G + 2), 3.6))
        ax = fig.subplots()
        x = np.arange(G)
        ax.errorbar(x, rate, yerr=[rate - lo, hi - rate], fmt="o", capsize=4)
        ax.set_xticks(
            x,
            [_label(grid, g) for g in range(G)],
            rotation=30 if G > 4 else 0,
            ha="right" if G > 4 else "center",
        )
        ax.set_ylim(0, 105)
        ax.set_xlim(-0.5, G - 0.5)
        ax.set_ylabel("capture success rate (%)")
        ax.set_xlabel(keys[0] if keys else "campaign")
        ax.set_title("Success rate, 95% Wilson interval")
        ax.grid(alpha=0.3)
    fig.tight_layout()
    paths.append(outdir / "success_rate.png")
    fig.savefig(paths[-1], dpi=120)

    # 2. Failure modes per grid point.
    modes = list(planner.FAILURE_MODES)
    n = np.maximum(sm["n_done"], 1)
    frac = np.array([100 * sm["count"][m] / n for m in modes])  # (modes, G)
    fig = Figure(figsize=(max(6.0, 0.9 * G * 1.0 + 5), 4.2))
    ax = fig.subplots()
    width = 0.8 / G
    for g in range(G):
        ax.bar(np.arange(len(modes)) + (g - (G - 1) / 2) * width, frac[:, g], width, label=_label(grid, g))
    ax.set_xticks(
        range(len(modes)),
        [m + (" *" if planner.FAILURE_MODES[m][1] else "") for m in modes],
        rotation=35,
        ha="right",
    )
    ax.set_ylabel("scenarios with the mode (%)")
    ax.set_title("Failure modes per grid point (* serious)")
    if G > 1:  # outside the axes, so that it never hides a bar
        ax.legend(
            fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0), title="grid point", title_fontsize=7
        )
    ax.grid(axis="y", alpha=0.3)
    fig.tight_layout()
    paths.append(outdir / "failure_modes.png")
    fig.savefig(paths[-1], dpi=120)

    # 3-4. Distributions of delta-v and duration, per grid point.
    done = rows["done"].astype(bool)
    for col, fname, xlabel in (
        ("delta_v", "delta_v.png", "approach delta-v (m/s)"),
        ("t_capture", "duration.png", "manoeuvre duration to capture t_f (s)"),
    ):
        fig = Figure(figsize=(9.0 if G > 1 else 6.4, 3.8))
        ax = fig.subplots()
        v_all = rows[col][done & np.isfinite(rows[col])]
        bins = np.histogram_bin_edges(v_all, bins=30) if v_all.size else 10
        for g in range(G):
            v = rows[col][done & (rows["grid_index"] == g) & np.isfinite(rows[col])]
            if v.size:
                ax.hist(
                    v,
                    bins=bins,
                    histtype="step",
                    linewidth=1.5,
                    label=f"{_label(grid, g)} (median {np.median(v):.3g})",
                )
        ax.set_xlabel(xlabel)
        ax.set_ylabel("scenarios")
        ax.set_title(f"Distribution of {xlabel.split(' (')[0]}")
        ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
        ax.grid(alpha=0.3)
        fig.tight_layout()
        paths.append(outdir / fname)
        fig.savefig(paths[-1], dpi=120)

    # 5. Failure drivers, when there is something to drive them.
    df = load(path)
    if quantities(df):
        paths.append(plot_drivers(df, outdir))
    return paths
