"""Adaptive LQR/APF guidance: the default scenario's approach, an independent
NumPy/scipy re-implementation of the closed loop, the effect of the adaptive
weights, batching and compilation."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from compile_count import count_compiles
from scipy.linalg import expm
from scipy_care import solve_continuous_are

from jaxplan import guidance
from jaxplan.scenario import default_scenario, guidance_grid, guidance_params

SCN = default_scenario()
P = guidance_params(SCN)
GRID = guidance_grid(SCN)
simulate = jax.jit(guidance.simulate, static_argnums=1)


@pytest.fixture(scope="module")
def run():
    return simulate(P, GRID)


def test_default_reaches_station_safely(run):
    g = SCN.guidance
    u_max = SCN.chaser.f_max / SCN.chaser.mass
    assert bool(run.arrived)
    k = int(run.i_arrival)
    assert 0 < k < GRID.n_steps
    x = np.asarray(run.x)
    assert np.linalg.norm(x[k, :3] - np.asarray(g.station)) < g.tol_r
    assert np.linalg.norm(x[k, 3:]) < g.tol_v
    assert float(run.t_arrival) == pytest.approx(k * g.dt)
    # Keep-out: h > 0 at every step, recomputed here from the trajectory.
    h = np.sum((x[:, :3] / np.asarray(SCN.target.keep_out)) ** 2, axis=1) - 1
    assert h.min() > 0
    assert float(run.min_keep_out_h) == pytest.approx(h.min(), rel=1e-12)
    # Thrust bound |u_i| <= u_MAX, and the station is held afterwards.
    assert np.abs(np.asarray(run.u)).max() <= u_max * (1 + 1e-12)
    assert np.linalg.norm(x[-1, :3] - np.asarray(g.station)) < g.tol_r
    # Delta-v is the integral of |u|_1 over the approach.
    u = np.asarray(run.u)[:k]
    assert float(run.delta_v) == pytest.approx(np.abs(u).sum() * g.dt, rel=1e-12)
    assert float(run.delta_v_l2) == pytest.approx(np.linalg.norm(u, axis=1).sum() * g.dt, rel=1e-12)
    # Sanity band: more than the straight-line minimum, well under 10x.
    assert 0.1 < float(run.delta_v) < 5.0


def numpy_closed_loop(scn, steps):
    """Second implementation: scipy's expm and CARE, the APF gradient by hand."""
    n = scn.orbit.n
    u_max = scn.chaser.f_max / scn.chaser.mass
    g = scn.guidance
    A = np.zeros((6, 6))
    A[:3, 3:] = np.eye(3)
    A[3, 0], A[3, 4], A[4, 3], A[5, 2] = 3 * n * n, 2 * n, -2 * n, -n * n
    B = np.vstack([np.zeros((3, 3)), np.eye(3)])
    M = np.zeros((9, 9))
    M[:6, :6], M[:6, 6:] = A, B
    E = expm(M * g.dt)
    Ad, Bd = E[:6, :6], E[:6, 6:]
    st = np.asarray(g.station)
    xd = np.concatenate([st, np.zeros(3)])
    c = np.asarray(scn.target.keep_out)
    dhat = st / np.linalg.norm(st)
    x = np.concatenate([scn.chaser.r0, scn.chaser.v0]).astype(float)
    d0 = np.linalg.norm(x[:3] - st)
    every = round(g.dt_lqr / g.dt)
    xs = [x]
    for k in range(steps):
        if k % every == 0:
            d = np.clip(np.linalg.norm(x[:3] - st), g.d_min, d0)
            alpha = (1 + np.log(d0 / d)) / d0
            beta = (1 + np.exp(-d / d0)) * d
            R = beta / u_max**2 * np.eye(3)
            Pm = solve_continuous_are(A, B, alpha * np.eye(6), R)
            K = np.linalg.solve(R, B.T @ Pm)
        r = x[:3]
        h = np.sum((r / c) ** 2) - 1
        e = np.exp(-abs(h) / (2 * g.k_h))
        gU = g.k_p * (
            (r / np.linalg.norm(r) - dhat) * e
            + (np.linalg.norm(r) - r @ dhat) * e * (-np.sign(h) / (2 * g.k_h)) * 2 * r / c**2
        )
        u = np.clip(-K @ (x - xd) - (A @ xd)[3:] - gU, -u_max, u_max)
        x = Ad @ x + Bd @ u
        xs.append(x)
    return np.array(xs)


def test_matches_independent_numpy_closed_loop(run):
    """scipy's CARE at every update against both ways of getting K: the
    direct solve to 1e-7 m, the 64-node gain schedule (relative error in K
    ~1e-7) to 2e-6 m over the first 400 s."""
    steps = 400
    ref = numpy_closed_loop(SCN, steps)
    direct = simulate(P, GRID._replace(gain_nodes=0))
    np.testing.assert_allclose(np.asarray(direct.x)[: steps + 1], ref, rtol=0, atol=1e-7)
    np.testing.assert_allclose(np.asarray(run.x)[: steps + 1], ref, rtol=0, atol=2e-6)


def test_adaptive_weights_change_the_trajectory_and_speed_it_up(run):
    fixed = simulate(P._replace(adaptive=jnp.asarray(False)), GRID)
    x_a, x_f = np.asarray(run.x), np.asarray(fixed.x)
    m = GRID.steps_per_lqr
    # Same weights (those at d0) until the first update, then the laws differ.
    np.testing.assert_array_equal(x_a[: m + 1], x_f[: m + 1])
    assert np.abs(x_a[2 * m + 1] - x_f[2 * m + 1]).max() > 1e-6
    assert bool(fixed.arrived)
    assert float(run.t_arrival) < 0.75 * float(fixed.t_arrival)


def batch(n, seed, grid_far=False):
    rng = np.random.default_rng(seed)
    d = rng.normal(size=(n, 3))
    if grid_far:
        d[:, 1] = np.abs(d[:, 1])  # starts on the far side of the target (+y)
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    rad = (30.0**3 + rng.uniform(size=n) * (100.0**3 - 30.0**3)) ** (1 / 3)
    pb = jax.tree_util.tree_map(lambda x: jnp.broadcast_to(x, (n,) + x.shape), P)
    return pb._replace(r0=jnp.asarray(d * rad[:, None]), v0=jnp.asarray(rng.normal(size=(n, 3)) * 0.01))


def test_vmap_equals_loop():
    pb = batch(3, 0)
    rb = guidance.simulate_batch(pb, GRID)
    for i in range(3):
        ri = simulate(jax.tree_util.tree_map(lambda x, i=i: x[i], pb), GRID)
        for a, b in zip(rb, ri, strict=True):
            np.testing.assert_allclose(np.asarray(a)[i], np.asarray(b), rtol=1e-9, atol=1e-12)


def test_one_compilation_for_batches_of_1000():
    grid = guidance.make_grid(
        SCN.guidance.dt, SCN.guidance.dt_lqr, 200.0
    )  # short horizon, same program shape
    with count_compiles() as counter:
        r1 = guidance.simulate_batch(batch(1000, 1), grid)
        jax.block_until_ready(r1)
        n_first = counter.count()
        # Different values, and a weak-typed leaf: still the same program.
        r2 = guidance.simulate_batch(batch(1000, 2)._replace(k_p=jnp.full(1000, 2e-2)), grid)
        jax.block_until_ready(r2)
    n_total = counter.count()
    assert n_first <= 1  # 0 if an earlier test compiled this exact program
    assert n_total == n_first
    assert not np.allclose(np.asarray(r1.x[:, -1]), np.asarray(r2.x[:, -1]))


def test_far_side_starts_go_around_the_keep_out_zone():
    rb = guidance.simulate_batch(batch(64, 3, grid_far=True), GRID)
    assert np.asarray(rb.arrived).all()
    assert np.asarray(rb.min_keep_out_h).min() > 0


@pytest.mark.slow
def test_thousand_shell_starts_full_horizon_one_program():
    """1,000 starts uniform in the 30-100 m shell on the default horizon: one
    compiled program, every start reaches the station outside the keep-out zone."""
    with count_compiles() as counter:
        rb = guidance.simulate_batch(batch(1000, 5), GRID)
        jax.block_until_ready(rb)
    assert counter.count() <= 1
    assert np.asarray(rb.arrived).all()
    assert np.asarray(rb.min_keep_out_h).min() > 0
    u_max = SCN.chaser.f_max / SCN.chaser.mass
    assert np.abs(np.asarray(rb.u)).max() <= u_max * (1 + 1e-12)


@pytest.mark.parametrize("d0", [30.0, 100.0])
def test_gain_table_matches_scipy_care(d0):
    """The scheduled gain against scipy's CARE at 60 distances between the
    nodes (and on them), for the default n, u_MAX and d_min."""
    from jaxplan import cw

    n = SCN.orbit.n
    u_max = SCN.chaser.f_max / SCN.chaser.mass
    d_min = SCN.guidance.d_min
    A, B = cw.matrices(jnp.asarray(n))
    tab = jax.jit(guidance.gain_table, static_argnums=5)(A, B, d0, d_min, u_max, guidance.GAIN_NODES)
    An, Bn = np.asarray(A), np.asarray(B)
    ds = np.geomspace(d_min, d0, 60)
    got = np.asarray(jax.vmap(lambda d: guidance.table_gain(tab, d))(jnp.asarray(ds)))
    for d, K in zip(ds, got, strict=True):
        alpha = (1 + np.log(d0 / d)) / d0
        R = (1 + np.exp(-d / d0)) * d / u_max**2 * np.eye(3)
        Kref = np.linalg.solve(R, Bn.T @ solve_continuous_are(An, Bn, alpha * np.eye(6), R))
        assert np.max(np.abs(K - Kref)) <= 3e-7 * np.max(np.abs(Kref))


def test_gain_table_and_direct_solve_fly_the_same_path(run):
    direct = simulate(P, GRID._replace(gain_nodes=0))
    np.testing.assert_allclose(np.asarray(run.x), np.asarray(direct.x), rtol=0, atol=1e-5)
    assert bool(direct.arrived) and int(direct.i_arrival) == int(run.i_arrival)


def test_shared_table_matches_scipy_care():
    """The orbit's shared table (one over ln ρ, ρ = α/β', for every scenario
    of a batch) against scipy's CARE with the weights α I, β' I themselves
    (where scipy solves them: β' <= 1e8), for GEO, the default and a low LEO
    n, at distances drawn over the range
    the table is documented for (u_MAX 1e-5 to 1 m/s², d_min 1 cm to 1 m,
    d0 up to 100 km), the extremes included."""
    from jaxplan import cw

    rng = np.random.default_rng(24)
    table = jax.jit(guidance.shared_table, static_argnums=1)
    for n in (7.3e-5, SCN.orbit.n, 1.2e-3):
        A, B = cw.matrices(jnp.asarray(n))
        An, Bn = np.asarray(A), np.asarray(B)
        tab = table(jnp.asarray(n), guidance.GAIN_NODES)
        cases = [(1.0, 0.01, 0.01, 0.01), (1e-5, 1e5, 1.0, 1e5), (1e-5, 1e5, 1.0, 1.0)]
        for _ in range(40):
            u, d0, dmin = 10 ** rng.uniform(-5, 0), 10 ** rng.uniform(0, 5), 10 ** rng.uniform(-2, 0)
            d0 = max(d0, dmin)
            cases.append((u, d0, dmin, float(np.exp(rng.uniform(np.log(dmin), np.log(d0))))))
        for u, d0, dmin, d in cases:
            alpha = (1 + np.log(d0 / d)) / d0
            beta = (1 + np.exp(-d / d0)) * d / u**2
            if beta <= 1e8:  # the weights themselves
                Kref = Bn.T @ solve_continuous_are(An, Bn, alpha * np.eye(6), beta * np.eye(3)) / beta
            else:
                # K = Bᵀ P / β' = Bᵀ P̃ with P̃ the CARE's solution for Q = (α/β') I,
                # R = I: scipy solves the unscaled form inaccurately at these
                # extremes (β' ~ 1e15 at u_MAX 1e-5 m/s², d 100 km; its K_z off
                # by 1e4). The reduction itself is checked on the other cases, and by the
                # flown path against the per-update Riccati solve below.
                Kref = Bn.T @ solve_continuous_are(An, Bn, (alpha / beta) * np.eye(6), np.eye(3))
            a, b = guidance.weights(d, d0, u, dmin)
            K = np.asarray(guidance.hermite(tab, jnp.log(a / b)))
            assert np.max(np.abs(K - Kref)) <= 3e-7 * np.max(np.abs(Kref)), (n, u, d0, dmin, d)


def test_shared_table_and_direct_solve_fly_the_same_path(run):
    shared = simulate(P, GRID._replace(shared_gain=True))
    direct = simulate(P, GRID._replace(gain_nodes=0))
    np.testing.assert_allclose(np.asarray(shared.x), np.asarray(direct.x), rtol=0, atol=1e-5)
    assert bool(shared.arrived) and int(shared.i_arrival) == int(direct.i_arrival) == int(run.i_arrival)


def _scans(jaxpr, length):
    for eqn in jaxpr.eqns:
        if eqn.primitive.name == "scan" and eqn.params["length"] == length:
            yield eqn
        for v in eqn.params.values():
            for sub in v if isinstance(v, (list, tuple)) else [v]:
                if hasattr(sub, "jaxpr"):
                    yield from _scans(sub.jaxpr if hasattr(sub.jaxpr, "eqns") else sub.jaxpr.jaxpr, length)


def test_shared_table_is_computed_once_for_a_batch_on_one_orbit():
    """Under vmap over starts (n the same), the shared table's node loop
    carries one 4×4 P, not one per scenario; with n batched it is per scenario."""
    nodes = guidance.shared_nodes(guidance.GAIN_NODES)
    grid = GRID._replace(shared_gain=True)
    r0s = jnp.asarray(np.random.default_rng(1).uniform(30, 60, (5, 3)))
    one = jax.make_jaxpr(jax.vmap(lambda r0: guidance.simulate(P._replace(r0=r0), grid)))(r0s)
    (scan,) = _scans(one.jaxpr, nodes)
    assert [v.aval.shape for v in scan.outvars[:3]] == [(4, 4)] * 3
    ns = jnp.full(5, P.n) * jnp.linspace(0.9, 1.1, 5)
    per = jax.make_jaxpr(jax.vmap(lambda n, r0: guidance.simulate(P._replace(n=n, r0=r0), grid)))(ns, r0s)
    (scan,) = _scans(per.jaxpr, nodes)
    assert [v.aval.shape for v in scan.outvars[:3]] == [(5, 4, 4)] * 3


def test_the_campaign_program_shares_the_table_unless_orbit_n_is_dispersed():
    import copy

    from tiny_campaign import TINY

    from jaxplan.campaign import campaign_from_dict
    from jaxplan.program import shared_gain, static_of

    camp = campaign_from_dict(copy.deepcopy(TINY))
    assert shared_gain(static_of(camp.grid()[0]), camp).grid.shared_gain
    d = copy.deepcopy(TINY)
    d["dispersions"]["orbit.n"] = {"dist": "uniform", "low": 1.0e-3, "high": 1.2e-3}
    camp = campaign_from_dict(d)
    assert not shared_gain(static_of(camp.grid()[0]), camp).grid.shared_gain


@pytest.mark.parametrize("grid", [GRID, GRID._replace(shared_gain=True), GRID._replace(gain_nodes=32)])
def test_arrival_row_is_the_full_pass_arrival(grid):
    """``arrival_row`` stops at the arrival; its row is the full pass's, for
    every lane of a batch (the arrived lanes held while the loop runs on),
    and ``n_steps`` for a base too weak to arrive within the horizon."""
    pb = batch(48, 7)
    weak = jnp.arange(48) % 8 == 3  # 1e-6 of the thrust: never arrives
    pb = pb._replace(u_max=jnp.where(weak, pb.u_max * 1e-6, pb.u_max))
    full = jax.jit(jax.vmap(lambda p: guidance.simulate(p, grid).i_arrival))(pb)
    rows = jax.jit(jax.vmap(lambda p: guidance.arrival_row(p, grid)))(pb)
    np.testing.assert_array_equal(np.asarray(rows), np.asarray(full))
    assert np.all(np.asarray(rows)[np.asarray(weak)] == grid.n_steps)
    assert np.all(np.asarray(rows)[~np.asarray(weak)] < grid.n_steps // 2)  # the others arrive early
