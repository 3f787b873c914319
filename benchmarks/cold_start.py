"""The README's main job from a cold and a warm start (issue 24): the wall
time of ``jaxplan sweep campaigns/smoke.yaml`` in a fresh process with an
empty ``JAXPLAN_CACHE_DIR``, then twice more on the cache it filled, for
this tree and, with ``--before``, an earlier commit's, in alternating
rounds.

    python benchmarks/cold_start.py --rounds 3
    python benchmarks/cold_start.py --before 8ceec47 --rounds 3 --json benchmarks/cold-start-cpu2.json
    python benchmarks/cold_start.py --before fa45588 --before-python /tmp/venv07/bin/python

``--before-python`` runs the earlier tree in another environment (its
dependencies as they were: another ``ml_dtypes``, say).

The install is not timed (the issue's "≤ 15 s plus install"): each tree is
run as ``python -m jaxplan`` with its package first on ``PYTHONPATH``, in
the Python that runs this script. The earlier tree is ``git archive <ref>
jaxplan`` in a temporary directory. Each run writes a new results file in a
temporary directory, as a first-time user's does.
"""

from __future__ import annotations

import argparse
import json
import shutil
import statistics
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))
from sweep_rate import _sweep, archive  # noqa: E402  (the same fresh-process run and archive)


def _run(tree: Path, cache: Path, out: Path, python: str | None = None) -> float:
    return _sweep(tree, cache, ROOT / "campaigns" / "smoke.yaml", ("-o", str(out)), python)


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--before", help="git ref of an earlier tree, timed in turn with this one")
    ap.add_argument("--before-python", help="the Python that runs the earlier tree (this one by default)")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--json", type=Path)
    a = ap.parse_args(argv)
    with tempfile.TemporaryDirectory() as d:
        d = Path(d)
        trees = {"after": d / "after"}
        shutil.copytree(ROOT / "jaxplan", trees["after"] / "jaxplan")
        if a.before:
            trees = {"before": d / "before", **trees}
            trees["before"].mkdir()
            archive(a.before, trees["before"])
        res = {t: {"cold_s": [], "warm_s": []} for t in trees}
        names = list(trees)
        for r in range(a.rounds):
            for t in names if r % 2 == 0 else names[::-1]:
                cache = d / f"cache-{t}-{r}"
                cache.mkdir()
                py = a.before_python if t == "before" else None
                res[t]["cold_s"].append(_run(trees[t], cache, d / f"{t}-{r}-cold.h5", py))
                for w in range(2):
                    res[t]["warm_s"].append(_run(trees[t], cache, d / f"{t}-{r}-warm{w}.h5", py))
                shutil.rmtree(cache)
            so_far = {t: {k: [round(x, 1) for x in v] for k, v in res[t].items()} for t in res}
            print(f"round {r + 1}:", so_far, flush=True)
    out = {
        "command": "jaxplan sweep campaigns/smoke.yaml -o <new file>; JAXPLAN_CACHE_DIR empty (cold), "
        "then filled (warm)",
        "before": a.before,
        "before_python": a.before_python,
        "rounds": a.rounds,
        "runs": res,
        "median": {t: {k: round(statistics.median(v), 2) for k, v in res[t].items()} for t in res},
    }
    print(json.dumps(out["median"], indent=1))
    if a.json:
        a.json.write_text(json.dumps(out, indent=1) + "\n")
    return out


if __name__ == "__main__":
    main()
