"""Failure drivers on real results files of synthetic rows: a driver built
in (serious failures above a tumble rate) is ranked first and significant;
outcomes independent of every dispersed value are reported significant in
no more campaigns than the stated level allows; the per-bin rates and the G
statistic against a hand count and scipy."""

import numpy as np
import pytest
from scipy.stats import chi2_contingency
from test_store import N1
from tiny_campaign import TINY

from jaxplan import planner, report, store
from jaxplan.campaign import campaign_from_dict

CAMP = campaign_from_dict({**TINY, "scenarios": 400, "sweep": {}, "retain": {"failures": 1, "successes": 1}})
BIT = planner.FAILURE_MODES["JOINT_RATE"][0]


def _outcome(bad):
    """Outcome arrays of rows that fail (JOINT_RATE) where ``bad``; zeros elsewhere."""
    n = len(bad)
    o = {"success": (~bad).astype(np.int8), "failures": np.where(bad, BIT, 0).astype(np.int32)}
    for m in store.METRICS:
        o[m] = np.zeros(n, np.int32 if m == "ik_iters" else float)
    shapes = {"t_way": (N1,), "q_way": (N1, 7), "qd_way": (N1, 7), "qd_cap": (7,), "station": (3,)}
    for k in store.TRAJECTORY:
        o[k] = np.zeros((n, *shapes.get(k, (N1, 3))))
    return o


def _file(path, fails):
    """400 rows with physical dispersed values; row i fails iff fails(rate_deg_s, rng)."""
    rng = np.random.default_rng(3)
    n = CAMP.scenarios
    axis = rng.normal(size=(n, 3))
    axis /= np.linalg.norm(axis, axis=1, keepdims=True)
    rate = rng.uniform(0.0087, 0.047, n)
    q = rng.normal(size=(n, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    r0 = rng.normal(size=(n, 3))
    r0 *= (rng.uniform(30, 60, n) / np.linalg.norm(r0, axis=1))[:, None]
    o = _outcome(fails(np.rad2deg(rate), rng))
    o["station"] = np.tile([-5.0, 0.0, 0.0], (n, 1))
    p = {"chaser.r0": r0, "target.q0": q, "target.omega0": axis * rate[:, None]}
    store.create(path, CAMP)
    store.write_chunk(path, CAMP, 0, np.arange(n), o, p, wall=1.0)
    store.finish(path)
    return path


def test_a_built_in_driver_is_ranked_first(tmp_path):
    path = _file(tmp_path / "d.h5", lambda r, rng: (r > 2.2) ^ (rng.random(len(r)) < 0.03))
    dr = report.drivers(store.load(path))
    top = dr.iloc[0]
    assert top["quantity"] == "tumble rate (deg/s)" and top["significant"] and top["p"] == 0.001
    assert top["rate"][-1] > 0.8 and top["rate"][0] < 0.1  # fast tumbles fail
    assert set(dr["quantity"]) >= {"start distance (m)", "spin axis to orbit normal (deg)"}
    assert "tumble rate (deg/s)" in report.drivers_table(path).splitlines()[1]


def test_independent_failures_are_rarely_called_significant(tmp_path):
    """20 campaigns whose failures are drawn independently of everything:
    Bonferroni at 5% allows a driver in about 1 of them; 4 or more would
    happen with probability 0.016."""
    df = store.load(_file(tmp_path / "n.h5", lambda r, rng: np.zeros(len(r), bool)))
    rng = np.random.default_rng(99)
    hits = 0
    for _ in range(20):
        df["failures"] = np.where(rng.random(len(df)) < 0.2, BIT, 0).astype(np.int32)
        hits += bool(report.drivers(df, n_perm=199)["significant"].any())
    assert hits <= 3


def test_bin_rates_and_g_against_a_hand_count_and_scipy(tmp_path):
    path = _file(tmp_path / "g.h5", lambda r, rng: rng.random(len(r)) < 0.1 + 0.2 * (r > 1.5))
    df = store.load(path)
    r = report.drivers(df).set_index("quantity").loc["tumble rate (deg/s)"]
    x = np.rad2deg(np.linalg.norm(df[[f"params.target.omega0[{i}]" for i in range(3)]].to_numpy(), axis=1))
    y = (df["failures"].to_numpy() & BIT) != 0
    edges = np.quantile(x, [0.2, 0.4, 0.6, 0.8])
    b = np.searchsorted(edges, x, side="right")
    k = np.array([y[b == i].sum() for i in range(5)])
    n = np.array([(b == i).sum() for i in range(5)])
    np.testing.assert_array_equal(r["n"], n)
    np.testing.assert_allclose(r["rate"], k / n)
    g, *_ = chi2_contingency(np.stack([k, n - k]), correction=False, lambda_="log-likelihood")
    assert r["G"] == pytest.approx(g, rel=1e-10)


@pytest.mark.slow  # 400 scenarios of the default planner, one cold compilation (about 1.5 min)
def test_real_campaign_with_a_built_in_driver(tmp_path):
    """campaigns/tumble-driver.yaml: tumbles of 0.5-6 deg/s, beyond what the
    arm can follow at the fast end. The real planner's failures are ranked
    to the tumble rate, by `jaxplan report` and per mode."""
    import subprocess
    import sys
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    out = tmp_path / "td.h5"
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "jaxplan",
            "sweep",
            str(root / "campaigns" / "tumble-driver.yaml"),
            "-o",
            str(out),
        ],
        capture_output=True,
        text=True,
        timeout=900,
    )
    assert r.returncode == 0, r.stderr
    dr = report.drivers(store.load(out))
    assert dr.iloc[0]["quantity"] == "tumble rate (deg/s)" and dr.iloc[0]["significant"]
    assert dr.iloc[0]["rate"][-1] > 3 * dr.iloc[0]["rate"][0]
    assert report.drivers(store.load(out), "JOINT_RATE").iloc[0]["quantity"] == "tumble rate (deg/s)"
    lines = report.drivers_table(out).splitlines()
    assert "tumble rate (deg/s)" in lines[1] and "*" in lines[1]


def test_a_matrix_dispersion_is_a_driver_by_its_dispersed_entries(tmp_path):
    # The Envisat-class campaigns disperse the inertia matrix: its columns are
    # params.target.inertia[i,j]; `jaxplan report` once failed on them.
    spec = {"dist": "uniform", "low": [[120, 0, 0], [0, 170, 0], [0, 0, 220]]}
    spec["high"] = [[180, 0, 0], [0, 230, 0], [0, 0, 280]]
    camp = campaign_from_dict(
        {**TINY, "scenarios": 400, "sweep": {}, "dispersions": {"target.inertia": spec}, "retain": {}}
    )
    rng = np.random.default_rng(5)
    n = camp.scenarios
    J = np.zeros((n, 3, 3))
    for i, (lo, hi) in enumerate([(120, 180), (170, 230), (220, 280)]):
        J[:, i, i] = rng.uniform(lo, hi, n)
    o = _outcome(J[:, 1, 1] > 215)
    path = tmp_path / "m.h5"
    store.create(path, camp)
    store.write_chunk(path, camp, 0, np.arange(n), o, {"target.inertia": J}, wall=1.0)
    store.finish(path)
    q = report.quantities(store.load(path))
    assert {"target.inertia[0,0]", "target.inertia[1,1]", "target.inertia[2,2]"} <= set(q)
    assert "target.inertia[0,1]" not in q  # constant: not a candidate
    np.testing.assert_array_equal(q["target.inertia[1,1]"], J[:, 1, 1])
    np.testing.assert_allclose(q["|target.inertia|"], np.linalg.norm(J.reshape(n, -1), axis=1))
    dr = report.drivers(store.load(path))
    assert dr.iloc[0]["quantity"] == "target.inertia[1,1]" and dr.iloc[0]["significant"]
    assert "target.inertia[1,1]" in report.drivers_table(path)
