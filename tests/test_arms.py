"""Arms of your own (issue 22): a campaign that gives only a DH table and the
limits runs, whatever its number of joints; the built-in arm is the named
preset ``srs7``; a per-joint key of the wrong length is named with both
lengths; and the manipulability of an arm of fewer than 6 joints is the
product of its Jacobian's singular values (numpy's SVD of a finite-difference
Jacobian, the independent reference)."""

import dataclasses
import math
import subprocess
import sys
from pathlib import Path

import jax.numpy as jnp
import numpy as np
import pytest
import yaml
from digests import hash_without_new_keys

from jaxplan import config, kinematics
from jaxplan.campaign import campaign_from_dict
from jaxplan.program import run_scenarios
from jaxplan.scenario import ARM_PRESETS, custom_arm, default_scenario, make_arm

H = math.pi / 2
DH6 = [[0.35, 0, H, 0], [0, 1.8, 0, 0], [0, 0, H, 0], [1.8, 0, -H, 0], [0, 0, H, 0], [0.3, 0, 0, 0]]
DH5 = DH6[:4] + [[0.3, 0, 0, 0]]


def limits(n, qd=0.08, qdd=0.04):
    return {"q_min": [-3.0] * n, "q_max": [2.0] * n, "qd_max": [qd] * n, "qdd_max": [qdd] * n}


def scenario(arm: dict):
    return config.scenario_from_dict({"arm": arm})


def test_the_default_arm_is_the_srs7_preset():
    s = default_scenario()
    assert s.arm.preset == "srs7" and s.arm == ARM_PRESETS["srs7"]
    assert scenario({"preset": "srs7"}) == s
    assert s.arm.branch_margin[3] == 0.15  # the tuned elbow margin belongs to the preset


@pytest.mark.parametrize("dh", [DH6, DH5], ids=["6 joints", "5 joints"])
def test_only_a_dh_table_and_limits_give_a_full_arm(dh):
    n = len(dh)
    a = scenario({"dh": dh, **limits(n)}).arm
    assert a.preset == "none"
    assert a.branch_margin == (0.0,) * n  # every joint free
    assert a.q0 == (-0.5,) * n  # the middle of [-3, 2]
    assert a.qd_max == (0.08,) * n and a.q_min == (-3.0,) * n
    # With the DH table alone, the limits too take their any-N defaults, as
    # documented: SSRMS's +-4.712 rad, 0.1 rad/s, 0.05 rad/s^2, margin 0.
    b = scenario({"dh": dh}).arm
    documented = {"q_min": -4.712, "q_max": 4.712, "qd_max": 0.1, "qdd_max": 0.05, "branch_margin": 0.0}
    for k, v in documented.items():
        assert getattr(b, k) == (v,) * n, k
    assert b.q0 == (0.0,) * n
    # The mount and tool are not per joint: the built-in arm's.
    assert b.mount == ARM_PRESETS["srs7"].mount and b.tool == ARM_PRESETS["srs7"].tool


@pytest.mark.parametrize(
    "arm,key,why",
    [
        ({"dh": DH6, "q0": [0.1] * 7}, "arm.q0", "7 values, but arm.dh has 6 rows"),
        ({"dh": DH5, "qd_max": [0.1] * 6}, "arm.qd_max", "6 values, but arm.dh has 5 rows"),
        ({"q_min": [-1.0] * 6}, "arm.q_min", "6 values, but arm.dh has 7 rows"),
        ({"preset": "srs7", "dh": DH6}, "arm.q0", "the preset 'srs7' has 7 values, but arm.dh has 6 rows"),
        ({"preset": "srs6"}, "arm.preset", "unknown arm; known: srs7, none; did you mean 'srs7'?"),
        ({"preset": "none"}, "arm.dh", "required for an arm of your own"),
        ({"dh": DH6, "branch_margin": [0, 0, 0, -0.1, 0, 0]}, "arm.branch_margin", "must be >= 0"),
    ],
)
def test_a_wrong_arm_is_one_message_naming_the_key(arm, key, why):
    with pytest.raises(config.ConfigError) as e:
        scenario(arm)
    assert e.value.key == key and why in str(e.value), str(e.value)
    assert "\n" not in str(e.value)


def test_a_wrong_length_from_the_console_is_one_line_exit_2(tmp_path):
    f = tmp_path / "c.yaml"
    f.write_text(yaml.safe_dump({"scenario": {"arm": {"dh": DH6, "q_max": [1.0] * 5}}}))
    r = subprocess.run([sys.executable, "-m", "jaxplan", "validate", str(f)], capture_output=True, text=True)
    assert r.returncode == 2 and "Traceback" not in r.stderr
    assert r.stderr.strip().splitlines() == [
        "jaxplan: error: scenario.arm.q_max = (1.0, 1.0, 1.0, 1.0, 1.0): 5 values, but arm.dh has 6 rows "
        "(one value per joint)"
    ]


def test_a_seven_row_table_alone_keeps_the_built_in_arms_joints():
    """A file from before presets that changed only the booms means the
    built-in arm with those booms: srs7's q0 and elbow margin stay."""
    dh = [list(r) for r in ARM_PRESETS["srs7"].dh]
    dh[2][0] = 2.0
    a = scenario({"dh": dh}).arm
    assert a.preset == "srs7" and a.q0 == ARM_PRESETS["srs7"].q0 and a.branch_margin[3] == 0.15
    b = scenario({"preset": "none", "dh": dh}).arm  # a 7-joint arm of your own: say so
    assert b.branch_margin == (0.0,) * 7 and b.q0 == (0.0,) * 7


@pytest.mark.parametrize(
    "camp,key,moved",
    [
        ({"sweep": {"arm.dh": [DH6]}}, "sweep.arm.dh[0]", "arm.q0"),
        (
            {"scenario": {"arm": {"dh": DH6}}, "sweep": {"arm.q_min": [[-3.0] * 6]}},
            "sweep.arm.q_min[0]",
            "arm.q0",
        ),
    ],
)
def test_a_swept_arm_key_that_would_move_defaulted_keys_is_refused(camp, key, moved):
    """A grid point changes the swept key alone; a value under which the
    arm's defaulted keys would differ (another N, limits that move the
    mid-range q0) is refused, naming it, instead of running another arm
    than the one validated."""
    with pytest.raises(config.ConfigError) as e:
        campaign_from_dict(camp)
    assert e.value.key == key and moved in e.value.why, str(e.value)
    # Given under scenario.arm, the same values run.
    ok = campaign_from_dict(
        {"scenario": {"arm": {"dh": DH6, "q0": [0.1] * 6}}, "sweep": {"arm.q_min": [[-3.0] * 6]}}
    )
    assert ok.grid()[0].scenario.arm.q_min == (-3.0,) * 6 and ok.grid()[0].scenario.arm.q0 == (0.1,) * 6


def test_an_arm_of_fewer_than_6_joints_needs_ik_damping():
    with pytest.raises(config.ConfigError) as e:
        config.scenario_from_dict({"arm": {"dh": DH5}, "planner": {"ik_damping": 0.0}})
    assert e.value.key == "planner.ik_damping" and "5 < 6 joints" in str(e.value)
    config.scenario_from_dict({"arm": {"dh": DH6}, "planner": {"ik_damping": 0.0}})  # 6 joints: allowed


def test_the_arm_preset_cannot_be_swept():
    with pytest.raises(config.ConfigError, match="sweep.arm.preset"):
        campaign_from_dict({"sweep": {"arm.preset": ["srs7", "none"]}})


def test_the_resolved_campaign_reloads_to_the_same_arm():
    c = campaign_from_dict({"scenario": {"arm": {"dh": DH5, **limits(5)}}})
    again = campaign_from_dict(yaml.safe_load(c.resolved_yaml()))
    assert again.scenario.arm == c.scenario.arm and again.config_hash() == c.config_hash()


def _fd_jacobian(arm, q, h=1e-6):
    """Central differences of FK: [ṙ; ω] columns, ω from the rotation's change."""
    T = jnp.eye(4)
    cols = []
    for i in range(len(q)):
        dq = np.zeros(len(q))
        dq[i] = h
        Tp = np.asarray(kinematics.forward(arm, T, jnp.asarray(q + dq)))
        Tm = np.asarray(kinematics.forward(arm, T, jnp.asarray(q - dq)))
        v = (Tp[:3, 3] - Tm[:3, 3]) / (2 * h)
        W = (
            (Tp[:3, :3] - Tm[:3, :3])
            / (2 * h)
            @ np.asarray(kinematics.forward(arm, T, jnp.asarray(q)))[:3, :3].T
        )
        cols.append(np.concatenate([v, [W[2, 1], W[0, 2], W[1, 0]]]))
    return np.stack(cols, axis=1)


@pytest.mark.parametrize("dh", [DH6, DH5, DH5[:3]], ids=["6", "5", "3"])
def test_manipulability_is_the_product_of_the_singular_values(dh):
    # No validation: a 3-joint arm cannot reach the default station.
    arm = make_arm(dataclasses.replace(default_scenario(), arm=custom_arm(tuple(map(tuple, dh)), {})))
    rng = np.random.default_rng(len(dh))
    for _ in range(3):
        q = rng.uniform(-2, 2, len(dh))
        ref = np.prod(np.linalg.svd(_fd_jacobian(arm, q), compute_uv=False))
        w = float(kinematics.manipulability(arm, jnp.asarray(q)))
        assert w == pytest.approx(ref, rel=1e-6)
        # The structure-of-arrays form the NOISBPP costs use agrees.
        o, z, _, p_ee = kinematics.frames_soa(arm, jnp.eye(4), jnp.asarray(q)[:, None])
        assert float(kinematics.manipulability_soa(o, z, p_ee)[0]) == pytest.approx(w, rel=1e-9)


@pytest.mark.slow  # a planner program per arm (about a minute of compilation each)
@pytest.mark.parametrize("dh", [DH6, DH5], ids=["6 joints", "5 joints"])
def test_an_arm_of_your_own_plans_end_to_end(dh):
    """A small campaign (N_S 8, N_int 4) of each arm through the campaign
    program: every scenario returns waypoints of N joints, finite metrics
    and a non-negative manipulability (the 500-scenario runs are in the
    issue's note and benchmarks/feasibility-arms-cpu2.json)."""
    camp = campaign_from_dict(
        {
            "seed": 5,
            "scenarios": 4,
            "batch": 4,
            "scenario": {
                "arm": {"dh": dh, **limits(len(dh), 0.1, 0.05)},
                "planner": {"n_samples": 8, "n_int": 4},
            },
            "dispersions": {"target.q0": {"dist": "rotation"}},
        }
    )
    out, params = run_scenarios(camp, 0, np.arange(4))
    assert out["q_way"].shape == (4, 5, len(dh))
    assert np.isfinite(out["pos_error"]).all() and np.isfinite(out["min_manipulability"]).all()
    assert (out["min_manipulability"] >= 0).all()
    assert params["target.q0"].shape == (4, 4)


def test_the_preset_label_is_not_hashed():
    """The arm's preset label only says where its values came from: it is not
    in the config hash, every arm value is. (From 6dd7a49 to issue 22 this
    kept the hash of the files written before presets; issue 23's inertial
    keys and dynamics columns changed every hash, on purpose: a file
    without those columns cannot be resumed into.)"""
    from jaxplan.campaign import load_campaign

    root = Path(__file__).resolve().parents[1]
    h = load_campaign(root / "campaigns" / "smoke.yaml").config_hash()
    smoke = config.read_yaml(root / "campaigns" / "smoke.yaml")
    labelled = campaign_from_dict({**smoke, "scenario": {"arm": {"preset": "srs7"}}})
    assert labelled.config_hash() == h
    # Without issue 23's keys, the hash of 6dd7a49 (before presets).
    assert hash_without_new_keys(load_campaign(root / "campaigns" / "smoke.yaml")) == (
        "b34bd730af7596e75a8c9334ee485e30f7550646888d326bcfe7728522f66b68"
    )
    # An arm value still changes it.
    c = campaign_from_dict({"scenario": {"arm": {"qd_max": [0.09] * 7}}})
    assert c.config_hash() != campaign_from_dict({}).config_hash()
