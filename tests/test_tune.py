"""``jaxplan tune``: the ES estimator and the optimiser on an objective with a
known optimum, the held-out comparison against a hand count and scipy,
Ctrl-C, the tuned file against the planner, and bad input."""

import math
import re
import subprocess
import sys

import numpy as np
import pytest
import scipy.stats
import yaml
from tiny_campaign import TINY

from jaxplan import cli
from jaxplan import tune as T
from jaxplan.campaign import campaign_from_dict
from jaxplan.config import scenario_from_dict
from jaxplan.program import run_scenarios
from jaxplan.scenario import get_value

CAMP = {k: v for k, v in TINY.items() if k != "sweep"} | {"name": "tune-tiny", "scenarios": 8}
OPT = {"planner.weights.position": 3.0, "planner.standoff": 1.0}


def _threshold(ids):
    # A per-scenario tolerance in (0.2, 1.7), fixed by the row.
    return 0.2 + 1.5 * ((np.asarray(ids) * 0.6180339887498949) % 1.0)


def fake_evaluate(camp, values, ids, g=0):
    """Scenario i succeeds when the settings are within its tolerance of OPT
    in log space: a step function of the settings, as the planner's is."""
    d = math.sqrt(sum(math.log(values[k] / x) ** 2 for k, x in OPT.items()))
    return d < _threshold(ids)


@pytest.fixture
def camp():
    return campaign_from_dict(CAMP)


def test_es_climbs_a_step_objective_toward_its_optimum(camp, monkeypatch):
    monkeypatch.setattr(T, "evaluate", fake_evaluate)
    res = T.tune(camp, list(OPT), steps=20, train=200, holdout=300, pairs=8, sigma=0.2, lr=0.1)
    d = [math.sqrt(sum(math.log(v[k] / x) ** 2 for k, x in OPT.items())) for v in res.values]
    assert d[0] == pytest.approx(math.hypot(math.log(10 / 3), math.log(2)))
    assert d[-1] < 0.5 * d[0], d
    assert res.train[-1] > res.train[0] + 0.3
    assert all(x > 0 for v in res.values for x in v.values())  # log map: never below 0
    # Kept: the step of the best smoothed training success.
    assert res.best_step == int(np.argmax(res.smooth))
    assert res.best == res.values[res.best_step]
    # Held-out: before and after, against a hand count and scipy.
    ids = np.arange(300)
    before, after = fake_evaluate(camp, res.start, ids), fake_evaluate(camp, res.best, ids)
    np.testing.assert_array_equal(res.before, before)
    np.testing.assert_array_equal(res.after, after)
    c = res.comparison()
    gained, lost = int(np.sum(~before & after)), int(np.sum(before & ~after))
    assert (c["gained"], c["lost"], c["before"], c["after"]) == (gained, lost, before.sum(), after.sum())
    assert c["p"] == pytest.approx(scipy.stats.binomtest(lost, gained + lost, 0.5).pvalue, rel=1e-9)
    assert c["p"] < 1e-6
    assert res.held_steps == [0, 5, 10, 15, 20]


def test_a_flat_objective_keeps_the_start(camp, monkeypatch):
    monkeypatch.setattr(T, "evaluate", lambda camp, values, ids, g=0: np.ones(len(ids), bool))
    res = T.tune(camp, list(OPT), steps=3, train=10, holdout=10, pairs=2)
    assert res.best_step == 0 and res.best == res.start  # the earliest on a tie
    assert res.values[1] == pytest.approx(res.start, rel=1e-14)  # a zero gradient: adam does not move


def test_ctrl_c_keeps_the_best_so_far(camp, monkeypatch, tmp_path, capsys):
    calls = [0]

    def interrupted(camp, values, ids, g=0):
        calls[0] += 1
        if calls[0] == 40:
            raise KeyboardInterrupt
        return fake_evaluate(camp, values, ids, g)

    monkeypatch.setattr(T, "evaluate", interrupted)
    res = T.tune(camp, list(OPT), steps=20, train=100, holdout=0, pairs=4)
    assert res.interrupted and 1 <= len(res.steps) < 21
    assert res.best == res.values[int(np.argmax(res.smooth))]
    # The command writes the best values so far and exits 130: the same
    # deterministic run in-process gives the values it must write.
    calls[0] = 0
    expect = T.tune(camp, list(OPT), steps=20, train=100, holdout=10, pairs=4)
    assert expect.interrupted and expect.best != expect.start
    calls[0] = 0
    path = tmp_path / "camp.yaml"
    path.write_text(yaml.safe_dump(CAMP))
    out = tmp_path / "tuned.yaml"
    argv = ["tune", str(path), "--keys", *OPT, "--train", "100", "--holdout", "10", "--pairs", "4"]
    argv += ["-o", str(out)]
    assert cli.main(argv) == 130
    err = capsys.readouterr().err
    assert "interrupted" in err and f"best values so far (step {expect.best_step})" in err
    s = scenario_from_dict(yaml.safe_load(out.read_text()))
    assert {k: get_value(s, k) for k in OPT} == expect.best
    assert "(interrupted)" in out.read_text()
    assert (tmp_path / "tune.png").stat().st_size > 10_000


def test_ctrl_c_in_the_final_held_out_evaluation_keeps_the_best(camp, monkeypatch):
    # Per step: the centre and 2 pairs (5 training calls); held-out rows at
    # steps 0 and 3. Step 1's training calls (7..11) alone succeed, so step 1
    # is kept, and its held-out rows are evaluated after the loop (call 23).
    calls, held = [0], []

    def evaluate(camp, values, ids, g=0):
        calls[0] += 1
        if len(ids) == 7:
            held.append(calls[0])
            if calls[0] == 23:
                raise KeyboardInterrupt
            return np.ones(7, bool)
        return np.full(len(ids), 7 <= calls[0] <= 11)

    monkeypatch.setattr(T, "evaluate", evaluate)
    res = T.tune(camp, list(OPT), steps=3, train=50, holdout=7, pairs=2, eval_every=10)
    assert held == [6, 22, 23] and res.best_step == 1
    assert res.interrupted and len(res.steps) == 4 and res.comparison() is None
    assert res.best == res.values[1]


def test_domains_round_trip():
    for p in (T.Param("planner.weights.position", 10.0), T.Param("planner.limit_margin", 0.99, 0.0, 1.0)):
        for x in (p.x0, 0.5 * p.x0, 0.3):
            assert p.to_x(p.to_z(x)) == pytest.approx(x, rel=1e-12)
        assert p.to_x(-50.0) > 0
    lm = T.Param("planner.limit_margin", 0.99, 0.0, 1.0)
    assert 0 < lm.to_x(-40) < lm.to_x(40) <= 1.0


# The real planner (compiling it takes about a minute): run by CI with -m slow.
@pytest.mark.slow
def test_real_planner_tune_writes_a_scenario_the_planner_honours(camp, tmp_path, capsys):
    path = tmp_path / "camp.yaml"
    path.write_text(yaml.safe_dump(CAMP))
    out = tmp_path / "tuned.yaml"
    keys = ["planner.weights.position", "planner.standoff"]
    argv = ["tune", str(path), "--keys", *keys, "--steps", "2", "--train", "4", "--holdout", "8"]
    argv += ["--pairs", "1", "--sigma", "0.5", "--lr", "0.5", "-o", str(out), "--plots", str(tmp_path / "p")]
    assert cli.main(argv) == 0
    printed = capsys.readouterr().out
    assert "McNemar exact p" in printed and "held-out: 8 scenarios" in printed
    assert (tmp_path / "p" / "tune.png").stat().st_size > 10_000
    text = out.read_text()
    assert text.startswith("# Tuned by: jaxplan tune")
    tuned = yaml.safe_load(text)
    s = scenario_from_dict(tuned)  # a valid scenario file
    assert s.planner.n_samples == 8  # the campaign's own settings are kept
    values = {k: float(get_value(s, k)) for k in keys}
    # ... and a campaign's 'scenario:' that plans exactly what tune evaluated.
    c2 = campaign_from_dict(CAMP | {"scenario": tuned})
    a, _ = run_scenarios(camp, 0, np.arange(8), values)
    b, _ = run_scenarios(c2, 0, np.arange(8))
    for k in ("success", "failures", "q_way", "delta_v"):
        np.testing.assert_array_equal(a[k], b[k])
    # The held-out rows are the campaign's own: the 'before' column is the campaign.
    base, _ = run_scenarios(camp, 0, np.arange(8))
    assert int(re.search(r"before\s+(\d+)", printed).group(1)) == int(base["success"].sum())
    # Refuses to overwrite without --force.
    assert cli.main(argv) == 2
    assert "--force" in capsys.readouterr().err


@pytest.mark.parametrize(
    "args, words",
    [
        (["--keys", "planner.weights.postion"], ["planner.weights.postion", "did you mean"]),
        (["--keys", "planner.n_samples"], ["planner.n_samples", "compiled program"]),
        (["--keys", "planner.sampling"], ["planner.sampling", "a string"]),
        (["--keys", "guidance.adaptive"], ["guidance.adaptive", "a switch"]),
        (["--keys", "guidance.station"], ["guidance.station", "3 numbers"]),
        (["--keys", "target.omega0"], ["target.omega0", "dispersed"]),
        (["--keys", "arm.branch_margin"], ["arm.branch_margin", "7 numbers"]),
        (["--keys", "planner.weights.position", "planner.weights.position"], ["named twice"]),
        (["--keys", "planner.standoff", "--steps", "0"], ["--steps", "0"]),
        (["--keys", "planner.standoff", "--sigma", "-1"], ["--sigma", "-1"]),
        (["--keys", "planner.standoff", "--grid", "3"], ["--grid", "3"]),
    ],
)
def test_bad_input_is_one_line_exit_2(args, words, tmp_path, capsys):
    path = tmp_path / "camp.yaml"
    path.write_text(yaml.safe_dump(CAMP))
    assert cli.main(["tune", str(path), *args, "-o", str(tmp_path / "t.yaml")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and all(w in err for w in words), err
    assert not (tmp_path / "t.yaml").exists()


def test_bad_keys_from_the_console_without_traceback(tmp_path):
    path = tmp_path / "camp.yaml"
    path.write_text(yaml.safe_dump(CAMP))
    for cmd in (
        ["tune", str(path), "--keys", "capture.window", "-o", str(tmp_path / "t.yaml")],
        ["sensitivity", str(path), "--wrt", "guidance.k_q"],
        ["sensitivity", str(path), "--wrt", "planner.n_int"],
    ):
        p = subprocess.run(
            [sys.executable, "-m", "jaxplan", *cmd], capture_output=True, text=True, timeout=300
        )
        lines = [ln for ln in p.stderr.splitlines() if ln.strip()]
        assert p.returncode == 2 and len(lines) == 1 and cmd[3] in lines[0], p.stderr
