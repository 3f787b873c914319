"""Stopping rules on their own (``jaxplan.stopping``), with synthetic rows: a
grid point with a true failure rate of 5% stops near the sample size theory
predicts; a demonstration stops as the exact bound says, or as unreachable;
the decision does not depend on the chunk size; bad ``stop`` sections get
one line naming the key. (The real sweep under a rule: tests/test_sweep.py.)"""

import numpy as np
import pytest
from tiny_campaign import TINY

from jaxplan import planner, stopping
from jaxplan.campaign import campaign_from_dict
from jaxplan.config import ConfigError

K_P = [0.01 + 0.001 * i for i in range(20)]  # 20 grid points, each its own random stream
BIT = planner.FAILURE_MODES["JOINT_RATE"][0]


def _camp(stop):
    return campaign_from_dict({**TINY, "scenarios": 50, "sweep": {"guidance.k_p": K_P}, "stop": stop})


def _run(camp, p_fail, chunk):
    """Drive a Plan as the sweep does, each row failing with probability
    p_fail (a pure function of the row). Returns (done, reasons)."""
    G, S = len(camp.grid()), camp.scenarios
    fail = np.random.default_rng(7).random(G * S) < p_fail
    plan = stopping.Plan(camp, np.zeros(G * S, bool), np.zeros(G * S, bool), np.zeros(G * S, np.int32), chunk)
    done = np.zeros(G * S, bool)
    while chunks := plan.take():
        for g, ids in chunks:
            rows = g * S + ids
            assert not done[rows].any()  # no chunk twice
            done[rows] = True
            plan.mark(g, ids, ~fail[rows], np.where(fail[rows], BIT, 0))
    reasons, n = stopping.state(camp, done, ~fail, np.where(fail, BIT, 0))
    np.testing.assert_array_equal(reasons, plan.reason)
    return done.reshape(G, S), reasons, n


def test_ci_half_width_stops_near_the_predicted_sample_size():
    """95% success, half-width 0.02: n = z^2 p (1 - p) / h^2 = 456 (normal
    approximation), in blocks of 50."""
    camp = _camp({"ci_half_width": 0.02, "max_scenarios": 3000})
    done, reasons, n = _run(camp, 0.05, chunk=16)
    theory = 1.959964**2 * 0.95 * 0.05 / 0.02**2
    assert (reasons == 1).all() and (n % 50 == 0).all()
    assert np.array_equal(done.sum(1), n)  # exactly the rows up to the stop, nothing beyond
    assert 0.85 * theory <= np.median(n) <= 1.2 * theory, (np.median(n), theory)


def test_demonstration_stops_as_the_exact_bound_says():
    camp = _camp({"demonstrate": {"failure_rate": 0.01}, "max_scenarios": 3000})
    # No failure: 1 - 0.05^(1/n) <= 0.01 first at n = 299, the block boundary after it 300.
    _, reasons, n = _run(camp, 0.0, chunk=7)
    assert (reasons == 1).all() and (n == 300).all()
    # A true 5% rate cannot demonstrate 1%: unreachable, long before the cap.
    _, reasons, n = _run(camp, 0.05, chunk=7)
    assert (reasons == 2).all() and n.max() <= 500


def test_cap_and_chunk_independence():
    camp = _camp({"ci_half_width": 0.001, "max_scenarios": 120, "block": 40})
    a, ra, na = _run(camp, 0.05, chunk=3)
    b, rb, nb = _run(camp, 0.05, chunk=7)
    np.testing.assert_array_equal(a, b)
    assert (ra == 3).all() and (na == 120).all() and np.array_equal(ra, rb)
    camp = _camp({"ci_half_width": 0.05, "max_scenarios": 600, "block": 30})
    a, ra, na = _run(camp, 0.2, chunk=4)
    b, rb, nb = _run(camp, 0.2, chunk=11)
    np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(na, nb)


BAD = [
    ({"max_scenarios": 100}, "stop", "exactly one rule"),
    ({"ci_half_width": 0.02}, "stop.max_scenarios", "required"),
    ({"ci_half_width": 0.7, "max_scenarios": 100}, "stop.ci_half_width", "between 0 and 0.5"),
    ({"ci_half_width": 0.02, "max_scenarios": 10}, "stop.max_scenarios", ">= 50"),
    ({"ci_half_width": 0.02, "max_scenarios": 100, "blok": 5}, "stop.blok", "did you mean 'block'"),
    (
        {"demonstrate": {"failure_rate": 1.5}, "max_scenarios": 100},
        "stop.demonstrate.failure_rate",
        "between",
    ),
    ({"demonstrate": 0.01, "max_scenarios": 100}, "stop.demonstrate", "mapping"),
]


@pytest.mark.parametrize("stop,key,why", BAD, ids=[b[1] for b in BAD])
def test_bad_stop_sections_name_the_key(stop, key, why):
    with pytest.raises(ConfigError) as e:
        _camp(stop)
    msg = str(e.value)
    assert "\n" not in msg and msg.startswith(key) and why in msg, msg


def test_resolved_campaign_with_a_rule_rebuilds_the_same():
    import yaml

    camp = _camp({"demonstrate": {"failure_rate": 0.01}, "max_scenarios": 400, "block": 25})
    again = campaign_from_dict(yaml.safe_load(camp.resolved_yaml()))
    assert again.config_hash() == camp.config_hash() and again.stop == camp.stop and again.scenarios == 400
    plain = campaign_from_dict({**TINY})
    assert "stop" not in plain.resolved()  # files written before the rules keep their hash
