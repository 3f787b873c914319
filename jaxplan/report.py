"""``jaxplan report``: the summary table and the campaign figures of a results file."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from . import planner
from .store import ResultsError, open_results

__all__ = ["summary_table", "plot_report"]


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
            grid = {k: f["grid"][k][...] for k in f["grid"]}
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
    return ", ".join(f"{k.split('.')[-1]}={_fmt(v[g])}" for k, v in grid.items())


def _fmt(v):
    v = v.item() if hasattr(v, "item") else v
    return f"{v:g}" if isinstance(v, float) else str(v)


def summary_table(path) -> str:
    """One line per grid point: success rate with its 95% Wilson interval,
    serious and minor rates, and the count of every failure mode."""
    sm, grid, rows, total = _read(path)
    G = len(sm["n_done"])
    modes = [m for m in planner.FAILURE_MODES if sm["count"][m].sum() > 0]
    head = ["grid point", "done", "success [95% CI]", "serious", "minor"] + modes
    lines = []
    for g in range(G):
        n = int(sm["n_done"][g])
        if n:
            lo, hi = 100 * sm["success_ci_low"][g], 100 * sm["success_ci_high"][g]
            sr = f"{100 * sm['success_rate'][g]:5.1f}% [{lo:.1f}, {hi:.1f}]"
            ser, mi = f"{100 * sm['serious_rate'][g]:.1f}%", f"{100 * sm['minor_rate'][g]:.1f}%"
        else:
            sr, ser, mi = "-", "-", "-"
        lines.append([_label(grid, g), str(n), sr, ser, mi] + [str(int(sm["count"][m][g])) for m in modes])
    widths = [max(len(r[i]) for r in [head] + lines) for i in range(len(head))]
    out = ["  ".join(h.ljust(w) for h, w in zip(head, widths, strict=True))]
    out += ["  ".join(c.ljust(w) for c, w in zip(r, widths, strict=True)) for r in lines]
    n_done = int(rows["done"].sum())
    out.append(f"{n_done} of {total} scenarios done" + ("" if n_done == total else " (resume with --resume)"))
    return "\n".join(out)


def plot_report(path, outdir) -> list[Path]:
    """Write the campaign figures to ``outdir``; returns their paths.

    ``success_rate.png`` (heat map over a 2-key sweep, else rate with error
    bars), ``failure_modes.png`` (fraction of scenarios per mode and grid
    point), ``delta_v.png`` and ``duration.png`` (distributions per grid point).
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
    return paths
