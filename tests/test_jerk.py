"""Jerk-limited joint trajectories (issue 23, ``arm.qddd_max``): the moving
average over τ of a primitive of minimum-acceleration segments
(``profiles.evaluate_chain``), and the planner that plans with it.

References, none of them the code's own output:
- the moving average computed by quadrature (composite Simpson) of the
  primitive evaluated point by point (``profiles.evaluate``), not by the
  closed-form integrals of ``segment_integral``;
- rates, accelerations and jerks by finite differences of θ alone;
- the closed-form bounds of the construction: |θ̇| ≤ max|Ṗ|, |θ̈| ≤ max|P̈|,
  |θ⃛| ≤ 2 max|P̈|/τ, and the end states (rest at t_start; θ_f, θ̇_f and
  θ̈ = 0 at t_f);
- the joint torques by ``dynamics.inverse_dynamics`` (tested against
  Pinocchio in test_dynamics) on a dense grid of the executed trajectory."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxplan import dynamics, planner, profiles
from jaxplan.scenario import default_scenario, plan_inputs

jax.config.update("jax_enable_x64", True)


def _waypoints(seed, n_seg=5, n=3, T=5.0, tau=1.0, v=0.05, a=0.05):
    """Random waypoints from rest whose primitive segments are within (v, a):
    each end rate drawn within reach of the last, each position inside the
    reachable interval for it (the last waypoint is the executed end,
    θ_f = P's end + θ̇_f τ/2)."""
    rng = np.random.default_rng(seed)
    q, qd = [rng.uniform(-0.3, 0.3, n)], [np.zeros(n)]
    for k in range(n_seg):
        Tk = T - tau if k == n_seg - 1 else T
        w = np.clip(qd[-1] + rng.uniform(-1, 1, n) * a * Tk * 0.9, -0.9 * v, 0.9 * v)
        lo = np.asarray(profiles.reach_min(qd[-1], w, Tk, v, a))
        hi = np.asarray(profiles.reach_max(qd[-1], w, Tk, v, a))
        q.append(q[-1] + lo + (hi - lo) * rng.uniform(0.05, 0.95, n))
        qd.append(w)
    q, qd = np.array(q), np.array(qd)
    q[-1] += 0.5 * tau * qd[-1]
    return jnp.asarray(q), jnp.asarray(qd)


def _prim(q, qd, T, tau):
    """The primitive's segments' arguments (q0, v0, q1, v1, T) for ``profiles.segment``."""
    q_p, T_seg = profiles.chain_primitive(q, qd, T, tau)
    return q_p[:-1], qd[:-1], q_p[1:], qd[1:], T_seg[:, None]


def _primitive_pointwise(q, qd, T, tau, v_cap, s):
    """The primitive P(s) (rest before 0, the segments, the coast after),
    by ``profiles.evaluate`` on each segment's points."""
    q_p, T_seg = (np.asarray(x) for x in profiles.chain_primitive(q, qd, T, tau))
    qd = np.asarray(qd)
    n_seg = len(T_seg)
    out = np.repeat(q_p[:1], len(s), axis=0)  # before 0: at rest
    k_of = np.minimum(np.floor(s / T).astype(int), n_seg - 1)
    for k in range(n_seg):
        sel = (s >= 0) & (k_of == k)
        u = s[sel] - k * T
        ends = (q_p[k][None], qd[k][None], q_p[k + 1][None], qd[k + 1][None])
        seg = profiles.segment(*ends, T_seg[k], v_cap[None])
        ev = np.asarray(profiles.evaluate(seg, *ends, T_seg[k], jnp.asarray(u)[:, None])[0])
        coast = (u > T_seg[k])[:, None]
        out[sel] = np.where(coast, q_p[-1] + qd[-1] * (u[:, None] - T_seg[k]), ev)
    return out


def test_the_chain_is_the_moving_average_of_its_primitive():
    T, tau, v_cap = 5.0, 1.0, jnp.full(3, 0.06)
    q, qd = _waypoints(1)
    # Points inside segments, at waypoints and near the ends.
    s = np.array([0.0, 0.3, 0.99, 1.0, 2.7, 4.5, 5.0, 5.2, 9.9, 12.34, 19.5, 20.0, 23.9, 24.6, 25.0])
    got = np.asarray(profiles.evaluate_chain(q, qd, T, v_cap, tau, jnp.asarray(s))[0])
    m = 2000  # Simpson intervals per window; each window also split at the primitive's kinks
    x = np.stack([np.linspace(si - tau, si, m + 1) for si in s])  # every window at once
    f = _primitive_pointwise(q, qd, T, tau, v_cap, x.reshape(-1)).reshape(len(s), m + 1, -1)
    w = np.ones(m + 1)
    w[1:-1:2], w[2:-1:2] = 4.0, 2.0
    ref = (w[None, :, None] * f).sum(1) * (tau / m) / 3.0 / tau
    # Simpson's error on a C¹ piecewise quadratic: O(h²) at the kinks.
    np.testing.assert_allclose(got, ref, atol=1e-9)


def test_the_chain_meets_its_end_states_and_bounds_by_finite_differences():
    T, tau, v, a = 5.0, 1.0, 0.05, 0.05
    v_cap = jnp.full(3, v)
    for seed in (2, 3, 4):
        q, qd = _waypoints(seed, T=T, tau=tau, v=v, a=a)
        n = q.shape[0] - 1
        h = 1e-3
        s = h * np.arange(int(round(n * T / h)) + 1)
        x, xd, xdd, xddd = (
            np.asarray(y) for y in profiles.evaluate_chain(q, qd, T, v_cap, tau, jnp.asarray(s))
        )
        # Rest at t_start; the capture state, with θ̈ = 0, at t_f.
        np.testing.assert_allclose(x[0], q[0], atol=1e-13)
        np.testing.assert_allclose(xd[0], 0.0, atol=1e-13)
        np.testing.assert_allclose(xdd[0], 0.0, atol=1e-13)
        np.testing.assert_allclose(x[-1], q[-1], atol=1e-12)
        np.testing.assert_allclose(xd[-1], qd[-1], atol=1e-12)
        np.testing.assert_allclose(xdd[-1], 0.0, atol=1e-12)
        # The returned rates, accelerations and jerks are the derivatives of θ.
        np.testing.assert_allclose(np.gradient(x, h, axis=0)[1:-1], xd[1:-1], atol=1e-7)
        # Central differences err by up to a jerk's jump · h/2 next to a kink of θ̈.
        j_pk = 2 * float(jnp.max(profiles.segment(*_prim(q, qd, T, tau), v_cap[None]).a)) / tau
        np.testing.assert_allclose(np.gradient(xd, h, axis=0)[1:-1], xdd[1:-1], atol=j_pk * h)
        # The bounds, by finite differences of θ alone.
        d1 = np.diff(x, axis=0) / h
        d2 = np.diff(x, n=2, axis=0) / h**2
        # Third differences on a 10 ms grid (at 1 ms, rounding /h³ reaches 1e-6).
        x10 = np.asarray(profiles.evaluate_chain(q, qd, T, v_cap, tau, jnp.asarray(s[::10]))[0])
        d3 = np.diff(x10, n=3, axis=0) / (10 * h) ** 3
        q_p, T_seg = profiles.chain_primitive(q, qd, T, tau)
        seg = profiles.segment(q_p[:-1], qd[:-1], q_p[1:], qd[1:], T_seg[:, None], v_cap[None])
        a_pk = np.asarray(seg.a).max(0)
        assert np.all(np.abs(d1) <= v * (1 + 1e-9))
        assert np.all(np.abs(d2) <= a_pk * (1 + 1e-6) + 1e-9)
        assert np.all(np.abs(d3) <= 2 * a_pk / tau * (1 + 1e-6) + 1e-8)
        # Not vacuous: the jerk reaches its bound (a full switch of P̈ within τ).
        assert np.max(np.abs(d3)) > 0.5 * np.max(2 * a_pk / tau)
        # No step in θ̈ anywhere (the bang-bang profiles have steps of 2a).
        assert np.max(np.abs(np.diff(xdd, axis=0))) < 2 * a_pk.max() / tau * h * (1 + 1e-6) + 1e-12


JERK = 0.1  # rad/s³: τ = 2 · 0.05 / 0.1 = 1 s
SCENARIO = default_scenario().replace(
    planner={"n_samples": 8, "n_int": 4, "dynamics_checks": True}, arm={"qddd_max": (JERK,) * 7}
)


@pytest.mark.slow  # the jerk-limited planner's program: two minutes of a 2-core CI worker
def test_the_planner_plans_executable_jerk_limited_trajectories():
    """Three scenarios: the executed trajectory (``joint_state``) checked by
    finite differences of θ alone against eqs. (6)–(8) and the jerk limit,
    its end on the capture state, and the checks' torque peak against a
    dense grid of inverse dynamics."""
    p, static = plan_inputs(SCENARIO)
    assert static.jerk and float(p.jerk_window) == 1.0
    # The base's actuators made strong enough to hold it (BASE_REACTION is
    # set on every default plan: test_dynamics_checks); the torques checked.
    p = p._replace(base_force_max=p.base_force_max * 1e3, base_torque_max=p.base_torque_max * 1e3)
    rows = [p._replace(omega0=p.omega0 * f) for f in (1.0, 0.5, 0.8)]
    batch = jax.tree_util.tree_map(lambda *xs: jnp.stack(xs), *rows)
    out = planner.plan_batch(batch, jnp.stack([jax.random.key(7)] * 3), static)
    arm = p.arm
    assert np.asarray(out.success).sum() >= 2, np.asarray(out.failures)
    for r in range(3):
        o = jax.tree_util.tree_map(lambda x, r=r: x[r], out)
        assert float(o.jerk_window) == 1.0
        t_way = np.asarray(o.t_way)
        h = 1e-2
        t = t_way[0] + h * np.arange(int(round((t_way[-1] - t_way[0]) / h)) + 1)
        q, qd, qdd = (np.asarray(x) for x in planner.joint_state(o, jnp.asarray(t)))
        d1 = np.diff(q, axis=0) / h
        d2 = np.diff(q, n=2, axis=0) / h**2
        d3 = np.diff(q, n=3, axis=0) / h**3
        ok = bool(o.success)
        if ok:  # eqs. (6)–(8) and the jerk limit on the executed trajectory
            assert np.all(np.abs(d1) <= np.asarray(arm.qd_max) * (1 + 1e-6))
            assert np.all(np.abs(d2) <= np.asarray(arm.qdd_max) * (1 + 1e-6))
            assert np.all((q >= np.asarray(arm.q_min) - 1e-9) & (q <= np.asarray(arm.q_max) + 1e-9))
        assert np.all(np.abs(d3) <= 2 * float(o.peak_qdd_frac) * np.asarray(arm.qdd_max) / 1.0 + 1e-6)
        if ok:
            assert np.all(np.abs(d3) <= JERK * (1 + 1e-6))
        # Ends: at rest at q0, on the capture state with θ̈ = 0 at t_f.
        np.testing.assert_allclose(q[0], np.asarray(p.q0), atol=1e-12)
        np.testing.assert_allclose(qd[0], 0.0, atol=1e-12)
        np.testing.assert_allclose(q[-1], np.asarray(o.q_way[-1]), atol=1e-11)
        np.testing.assert_allclose(qd[-1], np.asarray(o.qd_way[-1]), atol=1e-11)
        np.testing.assert_allclose(qdd[-1], 0.0, atol=1e-11)
        # The checks' torque peak (their points: substeps, the primitive's
        # switches and those + τ) against every point of a 10 ms grid, the
        # base held still (it moves ~1e-5 m/s at the station): within 1e-3.
        tau = jax.vmap(lambda a, b, c: dynamics.inverse_dynamics(arm, a, b, c)[0])(
            jnp.asarray(q), jnp.asarray(qd), jnp.asarray(qdd)
        )
        ref = float(jnp.max(jnp.abs(tau) / arm.tau_max[None]))
        np.testing.assert_allclose(float(o.peak_tau_frac), ref, rtol=1e-3)
        assert ref > 0.02  # not vacuous
