"""Joint segment profiles and fixed-time reachability (jaxplan.profiles)
against independent references: Ruckig's time-optimal double-integrator
trajectories, a brute-force search over end rates, and finite differences
of the evaluated trajectory."""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from ruckig import InputParameter, Result, Ruckig, Trajectory

from jaxplan import profiles

V, A = 0.1, 0.05


def _ruckig_reaches(dq, v0, v1, T):
    """Ruckig (jerk unbounded: the double integrator of eqs. 7-8) asked for a
    trajectory of at least T: feasible in exactly T iff it returns T."""
    inp = InputParameter(1)
    inp.current_position, inp.current_velocity, inp.current_acceleration = [0.0], [v0], [0.0]
    inp.target_position, inp.target_velocity, inp.target_acceleration = [dq], [v1], [0.0]
    inp.max_velocity, inp.max_acceleration, inp.max_jerk = [V], [A], [math.inf]
    inp.minimum_duration = T
    traj = Trajectory(1)
    res = Ruckig(1).calculate(inp, traj)
    return res in (Result.Working, Result.Finished) and traj.duration <= T * (1 + 1e-9)


def test_reachability_matches_ruckig():
    rng = np.random.default_rng(1)
    n_feasible = n = 0
    for _ in range(600):
        T = rng.uniform(0.5, 30.0)
        v0, v1 = rng.uniform(-V, V, 2)
        dq = rng.uniform(-1.2, 1.2) * V * T
        margin = min(
            dq - float(profiles.reach_min(v0, v1, T, V, A)), float(profiles.reach_max(v0, v1, T, V, A)) - dq
        )
        if abs(margin) < 1e-7:  # on the boundary: rounding decides
            continue
        ours = bool(profiles.reachable(dq, v0, v1, T, V, A))
        assert ours == _ruckig_reaches(dq, v0, v1, T), (T, v0, v1, dq)
        n_feasible += ours
        n += 1
    assert 100 < n_feasible < n - 100  # both answers well represented


def _dense(seg, q0, v0, q1, v1, T, n=4001):
    tau = np.linspace(0.0, T, n)
    q, qd, qdd = (np.asarray(x) for x in profiles.evaluate(seg, q0, v0, q1, v1, T, jnp.asarray(tau)))
    return tau, q, qd, qdd


def test_profile_meets_its_waypoints_and_limits_by_finite_differences():
    """Every reachable segment's profile joins the two states, and its
    finite-difference rates and accelerations (from q alone) stay within
    the limits; its peaks and range match dense sampling."""
    rng = np.random.default_rng(2)
    checked = 0
    for _ in range(300):
        T = rng.uniform(1.0, 20.0)
        q0 = rng.uniform(-1, 1)
        v0, v1 = rng.uniform(-V, V, 2)
        dq = rng.uniform(-1, 1) * V * T
        if not bool(profiles.reachable(dq, v0, v1, T, V, A)):
            continue
        seg = profiles.segment(q0, v0, q0 + dq, v1, T, V)
        tau, q, qd, qdd = _dense(seg, q0, v0, q0 + dq, v1, T)
        h = tau[1] - tau[0]
        assert abs(q[0] - q0) < 1e-12 and abs(q[-1] - (q0 + dq)) < 1e-9
        assert abs(qd[0] - v0) < 1e-12 and abs(qd[-1] - v1) < 1e-9
        assert np.max(np.abs(np.diff(q) / h)) <= V * (1 + 1e-7)
        assert np.max(np.abs(np.diff(q, 2) / h**2)) <= A * (1 + 1e-6)
        # q is the integral of q̇ (no jump between the phases).
        q_int = q0 + np.concatenate([[0.0], np.cumsum(0.5 * (qd[1:] + qd[:-1]) * h)])
        assert np.max(np.abs(q_int - q)) < 1e-6
        vpk, apk = (float(x) for x in profiles.segment_peaks(seg, v0, v1))
        assert (
            np.max(np.abs(qd)) - 1e-12 <= vpk <= np.max(np.abs(qd)) + A * h
        )  # the apex lies between samples
        assert apk >= np.max(np.abs(np.diff(q, 2) / h**2)) - 1e-6
        lo, hi = (float(x) for x in profiles.segment_range(seg, q0, v0, q0 + dq, v1, T))
        assert lo == pytest.approx(q.min(), abs=1e-7) and hi == pytest.approx(q.max(), abs=1e-7)
        checked += 1
    assert checked > 100


def test_rate_interval_against_brute_force():
    """The end rates w at a waypoint x for which both the segment from
    (q0, v0) and the rest of the way to (q_f, v_f) are reachable: the closed
    form against a search over a fine grid of w with the reachability test."""
    rng = np.random.default_rng(3)
    w_grid = np.linspace(-V, V, 20001)
    nonempty = 0
    for _ in range(200):
        T, R = rng.uniform(2.0, 10.0), rng.uniform(2.0, 60.0)
        q0, v0 = rng.uniform(-1, 1), rng.uniform(-V, V)
        qf, vf = q0 + rng.uniform(-1, 1) * V * (T + R), rng.uniform(-V, V)
        x = q0 + v0 * T + rng.uniform(-1, 1) * A * T * T / 2
        lo, hi = (float(v) for v in profiles.rate_interval(q0, v0, x, T, qf, vf, R, V, A))
        ok = np.asarray(profiles.reachable(x - q0, v0, w_grid, T, V, A)) & np.asarray(
            profiles.reachable(qf - x, w_grid, vf, R, V, A)
        )
        if not ok.any():
            assert lo > hi - 2e-5
            continue
        nonempty += 1
        step = w_grid[1] - w_grid[0]
        assert lo == pytest.approx(w_grid[ok].min(), abs=2 * step)
        assert hi == pytest.approx(w_grid[ok].max(), abs=2 * step)
        # The feasible rates are one interval.
        assert ok[np.argmax(ok) : len(ok) - np.argmax(ok[::-1])].all()
    assert nonempty > 50


def test_position_interval_holds_every_reachable_waypoint():
    rng = np.random.default_rng(4)
    for _ in range(100):
        T, R = 5.0, rng.uniform(5.0, 60.0)
        q0, v0 = 0.0, rng.uniform(-V, V)
        qf, vf = rng.uniform(-1, 1) * V * (T + R), rng.uniform(-V, V)
        lo, hi = (float(v) for v in profiles.position_interval(q0, v0, T, qf, vf, R, V, A))
        xs = np.linspace(-1.0, 1.0, 801)
        wl, wh = (np.asarray(v) for v in profiles.rate_interval(q0, v0, xs, T, qf, vf, R, V, A))
        feasible = xs[wl <= wh]
        if feasible.size:
            assert feasible.min() >= lo - 1e-12 and feasible.max() <= hi + 1e-12


def _ruckig_min_duration(dq, v0, v1, jerk):
    """Ruckig's time-optimal duration from (0, v0, 0) to (dq, v1, 0) under
    |q̇| ≤ V, |q̈| ≤ A, |jerk| ≤ jerk."""
    inp = InputParameter(1)
    inp.current_position, inp.current_velocity, inp.current_acceleration = [0.0], [v0], [0.0]
    inp.target_position, inp.target_velocity, inp.target_acceleration = [dq], [v1], [0.0]
    inp.max_velocity, inp.max_acceleration, inp.max_jerk = [V], [A], [jerk]
    traj = Trajectory(1)
    res = Ruckig(1).calculate(inp, traj)
    assert res in (Result.Working, Result.Finished)
    return traj.duration


_chain = jax.jit(profiles.evaluate_chain)  # one compilation for the 300 segments


def test_jerk_limited_segments_meet_their_states_and_limits():
    """A jerk-limited segment from rest (``evaluate_chain`` of one segment,
    τ = 2A/J): at both ends exactly the waypoint's (q, q̇) with q̈ = 0; its
    rates, accelerations and jerk consistent by finite differences of q
    alone; within V, A and J wherever its primitive is reachable; and then
    Ruckig's time-optimal jerk-limited trajectory between the same states is
    no longer than the segment (an independent proof that the segment is a
    feasible one)."""
    rng = np.random.default_rng(23)
    n_ok = 0
    for _ in range(300):
        T = rng.uniform(2.0, 30.0)
        J = 2 * A / rng.uniform(0.05 * T, 0.5 * T)  # τ from 5% to 50% of T
        tau = 2 * A / J
        v1 = rng.uniform(-V, V)
        dq = rng.uniform(-0.8, 0.8) * V * T
        q_way, qd_way = jnp.array([[0.0], [dq]]), jnp.array([[0.0], [v1]])
        t = np.linspace(0.0, T, 8001)
        q, qd, qdd, jerk = (
            np.asarray(x)[:, 0] for x in _chain(q_way, qd_way, T, jnp.array([V]), tau, jnp.asarray(t))
        )
        np.testing.assert_allclose([q[0], qd[0], qdd[0]], [0.0, 0.0, 0.0], atol=1e-12)
        np.testing.assert_allclose([q[-1], qd[-1], qdd[-1]], [dq, v1, 0.0], atol=1e-12)
        h = t[1] - t[0]
        q_p, T_seg = profiles.chain_primitive(q_way, qd_way, T, tau)
        seg = profiles.segment(q_p[0], 0.0, q_p[1], v1, T_seg[0], V)
        vpk, apk = (float(x[0]) for x in profiles.segment_peaks(seg, 0.0, v1))
        jpk = 2 * apk / tau
        # Central differences (interior points): q is C², its jerk piecewise constant.
        assert np.max(np.abs(np.gradient(q, h) - qd)[1:-1]) < jpk * h * h / 6 + 1e-12
        assert np.max(np.abs(np.gradient(qd, h) - qdd)[1:-1]) < jpk * h
        ok = bool(profiles.reachable(float(q_p[1, 0] - q_p[0, 0]), 0.0, v1, float(T_seg[0]), V, A))
        assert np.max(np.abs(qd)) <= vpk * (1 + 1e-9) and np.max(np.abs(qdd)) <= apk * (1 + 1e-9)
        assert np.max(np.abs(np.diff(qdd))) / h <= jpk * (1 + 1e-6)
        assert np.max(np.abs(jerk)) <= jpk * (1 + 1e-9)
        if ok:
            n_ok += 1
            assert vpk <= V * (1 + 1e-9) and apk <= A * (1 + 1e-9) and jpk <= J * (1 + 1e-9)
            assert _ruckig_min_duration(dq, 0.0, v1, J) <= T * (1 + 1e-9)
    assert 50 < n_ok < 250  # feasible and infeasible both represented
