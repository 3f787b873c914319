"""``jaxplan sensitivity``: every reported derivative against central finite
differences of the same campaign metric, the metrics against the planner's
own numbers, the t interval against scipy, and bad keys."""

import numpy as np
import pytest
import scipy.stats

from jaxplan import sensitivity as S
from jaxplan.campaign import campaign_from_dict
from jaxplan.program import run_scenarios
from jaxplan.tune import TuneError

CAMP = {
    "name": "sens",
    "seed": 5,
    "scenarios": 6,
    "batch": 6,
    "scenario": {"planner": {"n_samples": 8, "n_int": 4}},
    "dispersions": {
        "chaser.r0": {"dist": "shell", "radius": [30.0, 80.0]},
        "chaser.v0": {"dist": "normal", "mean": [0, 0, 0], "std": [0.01, 0.01, 0.01]},
        "target.q0": {"dist": "rotation"},
        "target.omega0": {"dist": "direction", "norm": [0.0087, 0.047]},
    },
}
KEYS = ["guidance.k_p", "chaser.f_max", "guidance.station", "target.radius"]


@pytest.fixture(scope="module")
def camp():
    return campaign_from_dict(CAMP)


@pytest.fixture(scope="module")
def sens(camp):
    return S.sensitivity(camp, KEYS, 6)


# Central differences with a relative step of 1e-6: small enough that no
# scenario's arrival row or saturation pattern changes within +-h (at 1e-4
# one f_max step moved the arrival row of a scenario, and dΔv/df_max off by
# 19%), large enough that rounding (~1e-16 / 1e-6) stays below 1e-8.
REL_STEP = 1e-6
RTOL = 1e-4  # relative to the derivative's own size, or ...
ATOL_REL = 1e-6  # ... to the metric's size over the parameter's (a derivative that is about 0)


@pytest.mark.slow  # the jacfwd program of the campaign metrics: 60-70 s to compile
def test_every_derivative_matches_central_differences_of_the_campaign_metric(camp, sens):
    theta = sens.theta
    for i, key in enumerate(KEYS):
        h = REL_STEP * theta[i]
        tp, tm = theta.copy(), theta.copy()
        tp[i] += h
        tm[i] -= h
        # The values come from the same compiled program as the derivatives.
        fp = S.campaign_metric(S.metrics(camp, KEYS, 6, tp, jacobian=True)[0])
        fm = S.campaign_metric(S.metrics(camp, KEYS, 6, tm, jacobian=True)[0])
        fd = (fp - fm) / (2 * h)
        ad = sens.deriv[:, i]
        tol = RTOL * np.abs(fd) + ATOL_REL * np.abs(sens.value) / theta[i]
        assert np.all(np.abs(ad - fd) <= tol), (key, ad, fd)
    # Not all about zero: Δv and the arrival time move with k_p and f_max,
    # the margins with the station distance.
    assert abs(sens.deriv[0, 1]) > 1e-3 and abs(sens.deriv[1, 1]) > 1.0
    assert abs(sens.deriv[1, 0]) > 1.0
    assert sens.deriv[2, 2] > 0.1 and sens.deriv[3, 2] > 0.1


# Compiles the planner besides the metrics (about a minute): run by CI with -m slow.
@pytest.mark.slow
def test_metrics_are_the_planners_own_numbers(camp, sens):
    v = S.metrics(camp, KEYS, 6, jacobian=True)[0]
    out, _ = run_scenarios(camp, 0, np.arange(6))
    np.testing.assert_allclose(v[:, 0], out["delta_v"], rtol=1e-12)
    np.testing.assert_allclose(v[:, 2], out["min_keep_out_h"], rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(v[:, 3], out["fov_margin_deg"], rtol=1e-10, atol=1e-12)
    # The interpolated crossing lies within the step before the planner's row.
    dt = camp.scenario.guidance.dt
    t = out["t_arrival"]
    assert np.all(np.isfinite(t))
    assert np.all((v[:, 1] > t - dt) & (v[:, 1] <= t + 1e-9)), (v[:, 1], t)


@pytest.mark.slow  # the jacfwd program of the campaign metrics: 60-70 s to compile
def test_fov_margin_derivative_by_the_target_radius_is_the_closed_form(camp, sens):
    # With the boresight on the target, the margin is fov/2 - asin(R/d) at the
    # closest distance d before t_f, so d margin / dR = -1/sqrt(d^2 - R^2),
    # with d recovered from the margin itself.
    R, half = 2.0, np.deg2rad(camp.scenario.chaser.fov_deg) / 2
    m = np.deg2rad(S.metrics(camp, KEYS, 6, jacobian=True)[0][:, 3])
    d = R / np.sin(half - m)
    expect = np.rad2deg(-1.0 / np.sqrt(d**2 - R**2))
    np.testing.assert_allclose(sens.per_scenario[:, 3, 3], expect, rtol=1e-9)
    assert np.all(sens.per_scenario[:, :3, 3] == 0)  # the radius plays no part in the guidance


@pytest.mark.slow  # the jacfwd program of the campaign metrics: 60-70 s to compile
def test_interval_and_elasticity(camp, sens):
    d = sens.per_scenario
    assert d.shape == (6, 4, 4)
    np.testing.assert_allclose(sens.deriv, d.mean(0), rtol=1e-12)
    half = scipy.stats.t.ppf(0.975, 5) * d.std(0, ddof=1) / np.sqrt(6)
    np.testing.assert_allclose(sens.half, half, rtol=1e-9)
    el, _ = sens.elasticity()
    np.testing.assert_allclose(el[0, 1], sens.theta[1] * sens.deriv[0, 1] / sens.value[0], rtol=1e-12)
    assert sens.theta[2] == pytest.approx(5.5)  # |guidance.station|


@pytest.mark.parametrize("df", [1, 2, 5, 30, 199])
def test_t_quantile_matches_scipy(df):
    assert S.t_quantile(df) == pytest.approx(scipy.stats.t.ppf(0.975, df), rel=1e-9)


@pytest.mark.parametrize(
    "key, words",
    [
        ("guidance.kp", ["guidance.kp", "not a scenario key", "guidance.k_p"]),
        ("capture.window", ["capture.window", "compiled program"]),
        ("planner.n_samples", ["planner.n_samples", "compiled program"]),
        ("planner.sampling", ["planner.sampling", "a string"]),
        ("chaser.r0", ["chaser.r0", "dispersed"]),
        ("arm.branch_margin", None),  # a vector with non-zero entries: allowed
    ],
)
def test_bad_keys_are_named(camp, key, words):
    if words is None:
        assert S.check_wrt(camp, [key]) == [key]
        return
    with pytest.raises(TuneError) as e:
        S.check_wrt(camp, [key])
    msg = str(e.value)
    assert "\n" not in msg and all(w in msg for w in words), msg
