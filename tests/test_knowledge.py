"""Planning on estimates, judged on the truth (issue 25, SPEC §2.6).

The error models against closed forms and scipy; the ``knowledge:`` and
``replan:`` sections' bad input, one line naming the key, exit 2; and a
knowledge campaign swept through ``jaxplan sweep`` into a real HDF5 file,
whose every claimed success is re-checked independently: the target's true
attitude propagated by scipy from ``params/`` (not ``attitude.propagate``),
the end-effector at t_f from the flown joint angles by the NumPy forward
kinematics of ``benchmarks/numpy_ref.py`` (not ``kinematics.forward``)."""

import copy
import subprocess
import sys
from pathlib import Path

import h5py
import jax
import jax.numpy as jnp
import numpy as np
import pytest
import yaml
from digests import hash_without_new_keys
from scipy.spatial.transform import Rotation
from tiny_campaign import TINY

from jaxplan import attitude
from jaxplan import knowledge as know
from jaxplan.campaign import campaign_from_dict
from jaxplan.config import ConfigError

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))
import truth_check  # noqa: E402  (scipy's propagation and the NumPy forward kinematics)

KNOW = {
    "target.q0": {"dist": "small_rotation", "std_deg": 0.05},
    "target.omega0": {"dist": "normal", "mean": [0, 0, 0], "std": [8.7e-5] * 3},
    "target.inertia": {"dist": "normal", "mean": 0, "std": 0.05},
    "target.grasp_position": {"dist": "normal", "mean": [0, 0, 0], "std": [0.002] * 3},
}


def test_compose_is_the_product_of_the_attitude_matrices():
    rng = np.random.default_rng(0)
    for _ in range(5):
        q, p = (x / np.linalg.norm(x) for x in rng.normal(size=(2, 4)))
        lhs = np.asarray(attitude.dcm(attitude.compose(jnp.asarray(q), jnp.asarray(p))))
        np.testing.assert_allclose(lhs, np.asarray(attitude.dcm(q)) @ np.asarray(attitude.dcm(p)), atol=1e-14)
    ident = jnp.asarray([0.0, 0.0, 0.0, 1.0])
    assert np.array_equal(np.asarray(attitude.compose(ident, jnp.asarray(p))), p)


@pytest.mark.parametrize("phi", [[0.3, -0.2, 0.5], [1e-7, 2e-7, -1e-7], [0.0, 0.0, 0.0]])
def test_rotation_quat_against_scipy(phi):
    """dcm(rotation_quat(φ)) = exp(−[φ×]): scipy's rotation by φ, transposed
    (a rotation of the frame)."""
    A = np.asarray(attitude.dcm(attitude.rotation_quat(jnp.asarray(phi))))
    np.testing.assert_allclose(A, Rotation.from_rotvec(phi).as_matrix().T, atol=1e-15)


def test_error_draws_have_the_stated_spread():
    """A small rotation of σ deg per axis: each rotation-vector component
    N(0, σ²); the inertia's relative error symmetric, its diagonal entries
    σ-spread; 20,000 draws, a 3% (≈ 4 standard errors) tolerance on σ."""
    d = know.parse("k", "target.q0", KNOW["target.q0"], np.zeros(4))
    keys = jax.random.split(jax.random.key(1), 20000)
    phi = jax.vmap(lambda k: know.error("target.q0", d, d.args, k))(keys)
    np.testing.assert_allclose(np.std(np.asarray(phi), axis=0), np.deg2rad(0.05), rtol=0.03)
    J = np.array([[150.0, -5.0, 3.0], [-5.0, 200.0, 8.0], [3.0, 8.0, 250.0]])  # products of inertia too
    dJ = know.parse("k", "target.inertia", KNOW["target.inertia"], J)
    eps = jax.vmap(lambda k: know.error("target.inertia", dJ, dJ.args, k))(keys)
    assert (
        np.std(np.asarray(eps)[:, 0, 1] - np.asarray(eps)[:, 1, 0]) > 0.05
    )  # the raw draws are not symmetric
    Jh = np.asarray(jax.vmap(lambda e: know.estimate("target.inertia", jnp.asarray(J), e))(eps))
    np.testing.assert_allclose(Jh, np.swapaxes(Jh, 1, 2))
    rel = Jh / J - 1.0
    np.testing.assert_allclose(np.std(rel[:, 0, 0]), 0.05, rtol=0.03)
    np.testing.assert_allclose(np.std(rel[:, 0, 1]), 0.05 / np.sqrt(2), rtol=0.03)  # the mean of two draws


def _camp(**top):
    d = copy.deepcopy(TINY)
    d.pop("sweep")
    d.update(top)
    return d


@pytest.mark.parametrize(
    "change,key,why",
    [
        (
            {"knowledge": {"chaser.r0": {"dist": "normal", "mean": 0, "std": 1}}},
            "knowledge.chaser.r0",
            "cannot be wrong",
        ),
        (
            {"knowledge": {"target.radius": {"dist": "normal", "mean": 0, "std": 1}}},
            "knowledge.target.radius",
            "cannot",
        ),
        (
            {"knowledge": {"target.omega0": {"dist": "normal", "mean": 0, "std": -1e-4}}},
            "knowledge.target.omega0.std",
            ">= 0",
        ),
        (
            {"knowledge": {"target.q0": {"dist": "small_rotation", "std_deg": -0.1}}},
            "knowledge.target.q0.std_deg",
            ">= 0",
        ),
        ({"knowledge": {"target.q0": {"dist": "rotation"}}}, "knowledge.target.q0.dist", "small_rotation"),
        (
            {"knowledge": {"target.omega0": {"dist": "small_rotation", "std_deg": 1}}},
            "knowledge.target.omega0.dist",
            "attitude",
        ),
        ({"knowledge": KNOW, "replan": {"every": 0}}, "replan.every", "> 0"),
        ({"knowledge": KNOW, "replan": {"every": -5}}, "replan.every", "> 0"),
        ({"knowledge": KNOW, "replan": {"every": 2.5}}, "replan.every", "guidance step"),
        ({"knowledge": KNOW, "replan": {"every": 7}}, "replan.every", "planner.dt_int"),
        ({"knowledge": KNOW, "replan": {"evry": 5}}, "replan.evry", "unknown key"),
        ({"replan": {"every": 5}}, "replan.every", "no knowledge"),
        (
            {"knowledge": KNOW, "sweep": {"knowledge.target.omega0.sd": [1e-4]}},
            "sweep.knowledge.target.omega0.sd",
            "no parameter",
        ),
        (
            {"knowledge": KNOW, "sweep": {"knowledge.target.q0.std_deg": [0.1, -1]}},
            "sweep.knowledge.target.q0.std_deg[1]",
            ">= 0",
        ),
        (
            {"knowledge": KNOW, "sweep": {"replan.every": [None, 3]}},
            "sweep.replan.every[1]",
            "planner.dt_int",
        ),
    ],
)
def test_bad_knowledge_and_replan_name_the_key(change, key, why):
    with pytest.raises(ConfigError) as e:
        campaign_from_dict(_camp(**change))
    assert str(e.value).startswith(key + " = ") and why in e.value.why, str(e.value)


def _sweep(tmp_path, camp: dict, timeout: int):
    """``jaxplan sweep`` on the campaign ``camp``, written to a file, in a subprocess."""
    f = tmp_path / "k.yaml"
    f.write_text(yaml.safe_dump(camp))
    cmd = [sys.executable, "-m", "jaxplan", "sweep", str(f)]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, cwd=tmp_path)


def test_bad_replan_is_one_line_exit_2(tmp_path):
    p = _sweep(tmp_path, _camp(knowledge=KNOW, replan={"every": 7}), 300)
    assert p.returncode == 2 and "Traceback" not in p.stderr
    lines = [ln for ln in p.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and "replan.every = 7" in lines[0], p.stderr
    assert not list(tmp_path.glob("**/*.h5"))


def test_swept_low_and_high_are_checked_together():
    """Each swept value is valid against the base spec; a grid point that
    pairs a swept low above a swept high is refused."""
    kn = {"target.omega0": {"dist": "uniform", "low": -1e-4, "high": 1e-4}}
    sweep = {"knowledge.target.omega0.low": [-1e-4, 5e-5], "knowledge.target.omega0.high": [0.0, 1e-4]}
    with pytest.raises(ConfigError) as e:
        campaign_from_dict(_camp(knowledge=kn, sweep=sweep))
    assert str(e.value).startswith("sweep (grid point 2") and "must be <= high" in e.value.why, str(e.value)


def test_no_knowledge_keeps_the_config_hash_and_resolves_back():
    # TINY's hash (without its sweep) as 5033a58, before knowledge:, computed
    # it (without issue 23's keys, which came later: tests/digests.py).
    assert (
        hash_without_new_keys(campaign_from_dict(_camp()))
        == "8669dd99ea222760d5bbf8c67a900fc51707f47c320bbe36579212895203c983"
    )
    plain = campaign_from_dict(_camp())
    assert "knowledge" not in plain.resolved() and "replan" not in plain.resolved()
    k = campaign_from_dict(_camp(knowledge=KNOW, sweep={"replan.every": [None, 5.0]}))
    again = campaign_from_dict(yaml.safe_load(k.resolved_yaml()))
    assert again.config_hash() == k.config_hash() != plain.config_hash()
    assert [gp.replan for gp in k.grid()] == [None, 5.0]


@pytest.mark.slow  # one planner program (about 40 s of compilation) and a sweep
def test_every_claimed_success_is_a_capture_of_the_true_target(tmp_path):
    """Knowledge at the issue's close-range levels, re-planned every Δt_int:
    the file keeps the truth under params/ and the first estimate under
    estimate/; every claimed success's end-effector at t_f (NumPy FK of
    the flown θ(t_f) on the stored base state) lies within the position
    tolerance of the true grasp point (scipy). Planned on the first
    estimate alone (grid point 0: other scenarios, the same error levels),
    the grasp is left far off (the knowledge matters)."""
    camp = _camp(
        scenarios=12,
        knowledge=KNOW,
        sweep={"replan.every": [None, 5.0]},
        retain={"failures": 12, "successes": 12},
        scenario={"planner": {"n_samples": 32}},
        output=str(tmp_path / "k.h5"),
    )
    p = _sweep(tmp_path, camp, 900)
    assert p.returncode == 0, p.stderr
    c = campaign_from_dict(camp)
    s = c.scenario
    arm = truth_check.arm_of(s)
    with h5py.File(tmp_path / "k.h5") as h:
        sc = h["scenarios"]
        keys = ("target.q0", "target.omega0", "target.inertia", "target.grasp_position")
        truth = {k: sc[f"params/{k}"][...] for k in keys}
        est = {k: sc[f"estimate/{k}"][...] for k in keys}
        # The estimate is off the truth by about the stated spread.
        assert 0 < np.median(np.abs(est["target.grasp_position"] - truth["target.grasp_position"])) < 0.01
        success, pos = sc["success"][...].astype(bool), sc["pos_error"][...]
        checked = 0
        for g in ("0", "1"):
            tr = {k: v[...] for k, v in h["trajectories"][g].items()}
            for i, row in enumerate(tr["row"]):
                if not tr["success"][i]:
                    continue
                m = truth_check.miss(
                    arm, {k: v[row] for k, v in truth.items()}, {k: v[i] for k, v in tr.items()}
                )
                assert m <= s.capture.tol_position, (row, m, pos[row])
                assert abs(m - pos[row]) < 1e-3  # the planner's own judgement on the truth agrees
                checked += 1
    n = c.scenarios
    # Issue 25's campaign re-planned every 5 s captures 97% (docs/uncertainty.md); 12 of them here.
    assert checked == success.sum() and success[n:].sum() >= 0.75 * n, (checked, success[n:].sum())
    assert success[:n].sum() <= 0.25 * n and np.median(pos[:n]) > 0.03  # one plan at t_start: far off


def test_the_station_is_re_chosen_on_arrival_and_flown_to():
    """``planner.knowledge.relocate`` on the default scenario, the inertia
    estimated 5% off and a fresh estimate at the provisional arrival: the
    base flies the first approach unchanged up to that arrival, then one
    continuous CW flight (every step x_{k+1} = Ad x_k + Bd u_k, with Ad, Bd
    from scipy's expm, not ``cw.discretize``) to the new station, where it
    arrives; and the new station faces the fixture's path over the window
    as the estimate at the arrival predicts it (scipy's integration of
    Euler's equations, not ``attitude.propagate``): it scores within one
    candidate stride of the best grasp direction there."""
    import numpy_ref
    from scipy.integrate import solve_ivp
    from scipy.linalg import expm

    from jaxplan.planner import horizon
    from jaxplan.planner.knowledge import relocate
    from jaxplan.scenario import default_scenario, plan_inputs

    jax.config.update("jax_enable_x64", True)
    p, static = plan_inputs(default_scenario())
    g = p.guidance
    p_est = p._replace(inertia=p.inertia * jnp.array([[1.05, 1.0, 1.0], [1.0, 0.97, 1.0], [1.0, 1.0, 1.02]]))
    tl = horizon.timeline(p_est, static)
    tq, tw = attitude.propagate(p.inertia, p.tq0, p.omega0, g.dt, static.grid.n_steps)
    tl_true = tl._replace(tq=tq, tw=tw)
    d_att, d_rate = jnp.array([8e-4, -5e-4, 3e-4]), jnp.array([5e-5, -8e-5, 2e-5])
    new = jax.jit(relocate, static_argnums=1)(p_est, static, tl, tl_true, d_att, d_rate)
    x0, x, u = np.asarray(tl.gres.x), np.asarray(new.gres.x), np.asarray(new.gres.u)
    i_a, i_arr = int(tl.gres.i_arrival), int(new.gres.i_arrival)
    assert bool(tl.gres.arrived) and bool(new.gres.arrived) and i_a < i_arr < static.grid.n_steps
    np.testing.assert_array_equal(x[: i_a + 1], x0[: i_a + 1])
    n, dt = float(g.n), float(g.dt)
    A = np.zeros((6, 6))
    A[:3, 3:] = np.eye(3)
    A[3, 0], A[3, 4], A[4, 3], A[5, 2] = 3 * n * n, 2 * n, -2 * n, -n * n
    M = expm(np.block([[A, np.eye(6)[:, 3:]], [np.zeros((3, 9))]]) * dt)
    Ad, Bd = M[:6, :6], M[:6, 6:]
    pred = x[:-1] @ Ad.T + u @ Bd.T
    assert np.max(np.abs(pred - x[1:])) < 1e-9 * (1 + np.max(np.abs(x)))
    st = np.asarray(new.station)
    assert np.linalg.norm(x[i_arr, :3] - st) < float(g.tol_r)
    assert abs(np.linalg.norm(st) - np.linalg.norm(np.asarray(g.station))) < 1e-12
    # The fixture's path over the window, predicted from the estimate at i_a.
    q_hat = np.asarray(attitude.compose(attitude.rotation_quat(d_att), tq[i_a]))
    Rq = Rotation.from_quat(q_hat)  # body -> LVLH is A(q)^T, scipy's as_matrix()
    assert np.allclose(Rq.as_matrix().T, numpy_ref.dcm(q_hat), atol=1e-12)
    J = np.asarray(p_est.inertia)
    Ji = np.linalg.inv(J)

    def rhs(_, y):
        q1, q2, q3, q4 = y[:4]
        xi = np.array([[q4, -q3, q2], [q3, q4, -q1], [-q2, q1, q4], [-q1, -q2, -q3]])
        w = y[4:]
        return np.concatenate([0.5 * xi @ w, Ji @ np.cross(J @ w, w)])

    i_lo = int(horizon.window_start(p_est, static, i_a, tl.m)) - i_a
    i_hi = i_lo + round(float(p.window[1] - p.window[0]) / dt)
    t_eval = np.arange(i_lo, i_hi + 1) * dt
    y0 = np.concatenate([q_hat, np.asarray(tw[i_a] + d_rate)])
    ys = solve_ivp(rhs, (0.0, t_eval[-1]), y0, t_eval=t_eval, method="DOP853", rtol=1e-11, atol=1e-13).y
    p_gr = np.asarray(p_est.grasp_p)
    r = np.stack([numpy_ref.dcm(q / np.linalg.norm(q)).T @ p_gr for q in ys[:4].T])
    u_gr = r / np.linalg.norm(r, axis=1)[:, None]
    cos_cone = np.cos(np.deg2rad(horizon.STATION_CONE_DEG))

    def score(v):
        return int(np.sum(u_gr @ (v / np.linalg.norm(v)) > cos_cone))

    best = max(score(c) for c in u_gr)
    assert score(st) >= best - horizon.STATION_STRIDE, (score(st), best)
    assert score(st) > score(np.asarray(tl.station)) or np.allclose(st, tl.station, atol=1e-3)
