"""The report's statistics against scipy and hand counts: the one-sided
Clopper-Pearson bound (k = 0 and k = n included), the scenarios needed to
demonstrate a rate, and ``--compare`` (Newcombe's interval, McNemar's exact
test) on two real results files written by the store."""

import numpy as np
import pytest
import yaml
from scipy.stats import beta, binomtest
from test_store import CAMP, S, _chunk

from jaxplan import cli, report, store
from jaxplan.campaign import campaign_from_dict


@pytest.mark.parametrize("n", [1, 7, 100, 5000])
@pytest.mark.parametrize("conf", [0.9, 0.95, 0.99])
def test_upper_bound_is_scipys_clopper_pearson(n, conf):
    for k in sorted({0, 1, n // 3, n - 1, n}):
        if k < 0:
            continue
        want = binomtest(k, n, alternative="less").proportion_ci(confidence_level=conf).high
        assert report.serious_upper_bound(k, n, conf) == pytest.approx(want, rel=1e-9, abs=1e-12), (k, n)


@pytest.mark.parametrize("n", [1, 7, 100, 5000])
def test_lower_bound_is_scipys_clopper_pearson(n):
    from jaxplan.stats import lower_bound

    for k in sorted({0, 1, n // 3, n - 1, n}):
        want = binomtest(k, n, alternative="greater").proportion_ci(confidence_level=0.95).low
        assert lower_bound(k, n, 0.95) == pytest.approx(want, rel=1e-9, abs=1e-12), (k, n)


def test_scenarios_to_demonstrate():
    # No failures: the success-run theorem, N = ln(1 - c) / ln(1 - p).
    assert report.scenarios_to_demonstrate(0, 24, 0.001) == int(np.ceil(np.log(0.05) / np.log(0.999)))
    # A rate below the target: the first N whose bound (real k, scipy's beta) reaches it.
    N = report.scenarios_to_demonstrate(8, 1000, 0.01)
    bound = lambda m: beta.ppf(0.95, 0.008 * m + 1, m - 0.008 * m)  # noqa: E731
    assert N > 1000 and bound(N) <= 0.01 < bound(N - 1)
    assert report.scenarios_to_demonstrate(3, 1000, 0.01) == 1000  # already shown: 0.0077 <= 0.01
    assert report.scenarios_to_demonstrate(20, 1000, 0.01) is None  # 2% observed: never


def _file(path, camp, flip=()):
    """A results file of synthetic rows (tests/test_store.py), with the
    success of the rows in ``flip`` inverted."""
    store.create(path, camp)
    for g in range(2):
        ids = np.arange(S)
        o, p = _chunk(g, ids)
        rows = g * S + ids
        o["success"] = np.where(np.isin(rows, flip), 1 - o["success"], o["success"]).astype(np.int8)
        store.write_chunk(path, camp, g, ids, o, p, wall=0.1)
    store.finish(path)
    return path


def test_compare_paired_files_gives_mcnemars_exact_p(tmp_path):
    a = _file(tmp_path / "a.h5", CAMP)
    b = _file(tmp_path / "b.h5", CAMP, flip=[0, 1, 2, 3, 4, 5, 6, 7, 13])
    sa = store.read(a)["scenarios/success"].astype(bool)
    sb = store.read(b)["scenarios/success"].astype(bool)
    res = report.compare(a, b)
    for g, r in enumerate(res):
        rows = slice(g * S, (g + 1) * S)
        a_only = int((sa[rows] & ~sb[rows]).sum())  # hand count of the discordant pairs
        b_only = int((~sa[rows] & sb[rows]).sum())
        assert r["paired"] and (r["a_only"], r["b_only"]) == (a_only, b_only)
        m = a_only + b_only
        want = binomtest(min(a_only, b_only), m, 0.5).pvalue if m else 1.0
        assert r["p"] == pytest.approx(want, rel=1e-12)
        assert r["diff"] == pytest.approx(sb[rows].mean() - sa[rows].mean())
        assert r["diff_low"] <= r["diff"] <= r["diff_high"]
    assert res[0]["a_only"] + res[0]["b_only"] == 8  # rows 0-7 flipped in grid point 0


def test_compare_unpaired_files_has_newcombes_interval_and_no_mcnemar(tmp_path):
    a = _file(tmp_path / "a.h5", CAMP)
    other = campaign_from_dict({**yaml.safe_load(CAMP.resolved_yaml()), "seed": 77})  # other scenarios
    b = _file(tmp_path / "b.h5", other, flip=[1, 2])
    for r in report.compare(a, b):
        assert not r["paired"] and "p" not in r
        # Newcombe's method 10 from the two Wilson intervals, written out here.
        la, ua = (x.item() for x in store.wilson(r["k_a"], r["n_a"]))
        lb, ub = (x.item() for x in store.wilson(r["k_b"], r["n_b"]))
        pa, pb = r["k_a"] / r["n_a"], r["k_b"] / r["n_b"]
        assert r["diff_low"] == pytest.approx(pb - pa - np.hypot(pb - lb, ua - pa))
        assert r["diff_high"] == pytest.approx(pb - pa + np.hypot(ub - pb, pa - la))


def test_report_command_prints_bound_and_comparison(tmp_path, capsys):
    a = _file(tmp_path / "a.h5", CAMP)
    b = _file(tmp_path / "b.h5", CAMP, flip=[0])
    assert cli.main(["report", str(a), "--compare", str(b), "--demonstrate", "0.05"]) == 0
    out = capsys.readouterr().out
    assert "P(serious failure) <=" in out and "to show <= 0.05" in out and "McNemar p" in out
    assert cli.main(["report", str(a), "--confidence", "1.5"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--confidence" in err[0]
    assert cli.main(["report", str(a), "--compare", str(tmp_path / "none.h5")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "no such results file" in err[0]
