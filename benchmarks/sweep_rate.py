"""The user's figure of issue 24: ``jaxplan sweep campaigns/bench.yaml`` on
all cores, in scenarios/s with compilation left out, for this tree and an
earlier commit, measured side by side in one run.

    python benchmarks/sweep_rate.py                        # against ca00333, 5 rounds
    python benchmarks/sweep_rate.py --before ca00333 --rounds 5 --json benchmarks/sweep-rate-cpu2.json

The rate is differential, as the issue measured it: the wall time of a
2,200-scenario sweep less that of a 200-scenario one (each ``jaxplan sweep
--force`` in a fresh process, as a user runs it), over the 2,000 scenarios
between them. Start-up, the program load from the persistent cache and the
first batch cancel out. Each tree first runs once to fill its own cache
(a temporary ``JAXPLAN_CACHE_DIR`` per tree, so neither reads the other's).

The earlier tree is ``git archive <ref> jaxplan`` unpacked in a temporary
directory and put first on ``PYTHONPATH`` (``python -m jaxplan``); both run
this tree's ``campaigns/bench.yaml`` with only ``scenarios`` and ``output``
changed. The rounds alternate which tree goes first, and the ratio is the
median of the per-round ratios: the speed of this machine drifts (docs/scaling.md).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[1]
BEFORE = "ca00333"  # main when issue 24 was measured (the parent of its first commit, a794956)


def archive(ref: str, dest: Path) -> None:
    """``git archive <ref> jaxplan`` of this repository unpacked in ``dest``
    (the earlier tree of the benchmarks that compare two)."""
    arch = subprocess.run(
        ["git", "-C", str(ROOT), "archive", ref, "jaxplan"], check=True, capture_output=True
    )
    subprocess.run(["tar", "-x", "-C", str(dest)], input=arch.stdout, check=True)


def _sweep(tree: Path, cache: Path, yml: Path, extra=("--force",), python: str | None = None) -> float:
    """Wall time of ``jaxplan sweep yml *extra`` in a fresh process, with the
    package of ``tree``, the compilation cache ``cache`` and the Python
    ``python`` (this one's by default)."""
    env = dict(os.environ, PYTHONPATH=str(tree), JAXPLAN_CACHE_DIR=str(cache))
    env.pop("JAXPLAN_NO_CACHE", None)
    t0 = time.perf_counter()
    subprocess.run(
        [python or sys.executable, "-m", "jaxplan", "sweep", str(yml), *extra],
        env=env,
        check=True,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        cwd=tree,
    )
    return time.perf_counter() - t0


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--before", default=BEFORE, help="git ref of the earlier tree")
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--small", type=int, default=200)
    ap.add_argument("--large", type=int, default=2200)
    ap.add_argument("--json", type=Path)
    a = ap.parse_args(argv)
    with tempfile.TemporaryDirectory() as d:
        d = Path(d)
        trees = {"before": d / "before", "after": d / "after"}
        for name, ref in (("before", a.before), ("after", None)):
            trees[name].mkdir()
            if ref is None:  # this working tree, as it is
                subprocess.run(["cp", "-r", str(ROOT / "jaxplan"), str(trees[name])], check=True)
            else:
                archive(ref, trees[name])
            (d / f"cache-{name}").mkdir()
        camp = yaml.safe_load((ROOT / "campaigns" / "bench.yaml").read_text())
        ymls = {}
        for n in (a.small, a.large):
            ymls[n] = d / f"bench-{n}.yaml"
            ymls[n].write_text(yaml.safe_dump({**camp, "scenarios": n, "output": str(d / f"bench-{n}.h5")}))
        for name in trees:  # compile once into each tree's cache
            t = _sweep(trees[name], d / f"cache-{name}", ymls[a.small])
            print(f"{name}: first run (compiles) {t:.1f} s", flush=True)
        rates = {"before": [], "after": []}
        for r in range(a.rounds):
            order = ("before", "after") if r % 2 == 0 else ("after", "before")
            for name in order:
                cache = d / f"cache-{name}"
                t_s = _sweep(trees[name], cache, ymls[a.small])
                t_l = _sweep(trees[name], cache, ymls[a.large])
                rates[name].append((a.large - a.small) / (t_l - t_s))
            print(
                f"round {r}: " + ", ".join(f"{k} {v[-1]:.1f}" for k, v in rates.items()) + " scenarios/s",
                flush=True,
            )
    ratios = [x / y for x, y in zip(rates["after"], rates["before"], strict=True)]
    out = {
        "machine": f"{platform.machine()}, {os.cpu_count()} CPUs, {platform.processor() or ''}".strip(", "),
        "before": a.before,
        "sizes": [a.small, a.large],
        "before_scenarios_per_s": [round(x, 1) for x in rates["before"]],
        "after_scenarios_per_s": [round(x, 1) for x in rates["after"]],
        "before_median": round(statistics.median(rates["before"]), 1),
        "after_median": round(statistics.median(rates["after"]), 1),
        "ratio_median": round(statistics.median(ratios), 3),
    }
    print(json.dumps(out))
    if a.json:
        a.json.write_text(json.dumps(out, indent=2) + "\n")
    return out


if __name__ == "__main__":
    main()
