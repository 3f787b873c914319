"""Scenario files: defaults, and one clear message per bad value."""

import subprocess
import sys

import pytest

from jaxplan import config
from jaxplan.scenario import default_scenario

# Joint 3 has q_min = q_max = 0.
BAD_LIMITS = (
    "arm:\n  q_min: [0, 0, 0, 0, 0, 0, 0]\n  q_max: [1, 1, 0, 1, 1, 1, 1]\n"
    "  q0: [0.5, 0.5, 0, 0.5, 0.5, 0.5, 0.5]\n"
)


EYE = [[1, 0, 0], [0, 1, 0], [0, 0, 1]]


def test_empty_file_is_the_default(tmp_path):
    f = tmp_path / "s.yaml"
    f.write_text("")
    assert config.load_scenario(f) == default_scenario()


def test_values_reach_the_scenario(tmp_path):
    f = tmp_path / "s.yaml"
    f.write_text("planner:\n  n_samples: 32\n  weights: {position: 3.5}\nchaser:\n  r0: [1, -40, 2]\n")
    s = config.load_scenario(f)
    assert s.planner.n_samples == 32
    assert s.planner.weights.position == 3.5
    assert s.chaser.r0 == (1.0, -40.0, 2.0)


@pytest.mark.parametrize(
    "text,key",
    [
        ("planner:\n  n_sample: 10\n", "planner.n_sample"),
        (
            BAD_LIMITS,
            "arm.q_min[2]",
        ),
        ("planner:\n  n_samples: 0\n", "planner.n_samples"),
        ("chaser:\n  mass: -1\n", "chaser.mass"),
        ("guidance:\n  dt: 0\n", "guidance.dt"),
        ("target:\n  inertia: [[1, 0, 0], [0, -2, 0], [0, 0, 3]]\n", "target.inertia"),
        ("planner:\n  n_samples: 2.5\n", "planner.n_samples"),
        ("chaser:\n  r0: [1, 2]\n", "chaser.r0"),
        ("guidance:\n  station: [0, -30, 0]\n", "guidance.station"),
        ("guidance:\n  station: [0, -2, 0]\n", "guidance.station"),
        ("bogus: 1\n", "bogus"),
        ("arm:\n  branch_margin: [0, 0, 0, -0.1, 0, 0, 0]\n", "arm.branch_margin"),
        ("arm:\n  branch_margin: [0.1, 0.1]\n", "arm.branch_margin"),
        # The arm's and the base's inertial parameters (issue 23).
        ("arm:\n  link_mass: [20, 15, -40, 15, 40, 15, 19]\n", "arm.link_mass"),
        ("arm:\n  tau_max: [100, 100, 100]\n", "arm.tau_max"),
        ("arm:\n  tau_max: [100, 100, 100, 0, 100, 100, 100]\n", "arm.tau_max"),
        ("arm:\n  link_com: [[0, 0, 0], [0, 0, 0]]\n", "arm.link_com"),
        (
            f"arm:\n  link_inertia: {[EYE] * 6 + [[[1, 0, 0], [0, -1, 0], [0, 0, 1]]]}\n",
            "arm.link_inertia[6]",
        ),
        (f"arm:\n  link_inertia: {[[[1, 0, 0], [0, 1, 0], [0, 0, 3]]] * 7}\n", "arm.link_inertia[0]"),
        ("chaser:\n  inertia: [[100, 0, 0], [0, 100, 0], [0, 0, 250]]\n", "chaser.inertia"),
        ("chaser:\n  inertia: [[100, 5, 0], [0, 100, 0], [0, 0, 100]]\n", "chaser.inertia"),
        ("chaser:\n  torque_max: -1\n", "chaser.torque_max"),
        # The joint jerk limit (issue 23): all > 0 or all 0, and a window under dt_int.
        ("arm:\n  qddd_max: [0.1, 0.1, 0.1, 0, 0.1, 0.1, 0.1]\n", "arm.qddd_max"),
        ("arm:\n  qddd_max: [0.1, 0.1, 0.1, -0.1, 0.1, 0.1, 0.1]\n", "arm.qddd_max"),
        ("arm:\n  qddd_max: [0.1, 0.1]\n", "arm.qddd_max"),
        ("arm:\n  qddd_max: [0.1, 0.1, 0.1, 0.01, 0.1, 0.1, 0.1]\n", "arm.qddd_max"),
        ("chaser:\n  mode: free-float\n", "chaser.mode"),
        # The configuration cloud's precision (issue 24).
        ("planner:\n  cloud_precision: float16\n", "planner.cloud_precision"),
        (
            "chaser:\n  mode: free-floating\narm:\n  qddd_max: [0.1, 0.1, 0.1, 0.1, 0.1, 0.1, 0.1]\n",
            "chaser.mode",
        ),
    ],
)
def test_bad_values_name_the_key(tmp_path, text, key):
    f = tmp_path / "s.yaml"
    f.write_text(text)
    with pytest.raises(config.ConfigError) as e:
        config.load_scenario(f)
    assert e.value.key == key
    assert str(e.value).startswith(key + " = ")


def test_unknown_key_suggests_the_right_one(tmp_path):
    f = tmp_path / "s.yaml"
    f.write_text("planner:\n  n_sample: 10\n")
    with pytest.raises(config.ConfigError, match="did you mean 'n_samples'"):
        config.load_scenario(f)


@pytest.mark.parametrize(
    "text,key",
    [
        ("planner:\n  n_sampels: 10\n", "planner.n_sampels"),
        (
            BAD_LIMITS,
            "arm.q_min[2]",
        ),
        ("planner:\n  n_samples: 0\n", "planner.n_samples"),
        ("planner: [1, 2\n", "s.yaml"),
        ("arm:\n  link_mass: [20, 15, -40, 15, 40, 15, 19]\n", "arm.link_mass"),
        ("chaser:\n  inertia: [[100, 0, 0], [0, 100, 0], [0, 0, 250]]\n", "chaser.inertia"),
        ("arm:\n  tau_max: [100, 100]\n", "arm.tau_max"),
        ("arm:\n  qddd_max: [0.1, 0.1, 0.1, 0.01, 0.1, 0.1, 0.1]\n", "arm.qddd_max"),
    ],
)
def test_plan_command_rejects_bad_files_in_one_line(tmp_path, text, key):
    f = tmp_path / "s.yaml"
    f.write_text(text)
    p = subprocess.run(
        [sys.executable, "-m", "jaxplan", "plan", str(f)], capture_output=True, text=True, timeout=300
    )
    assert p.returncode == 2
    assert "Traceback" not in p.stderr and p.stdout == ""
    lines = [ln for ln in p.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and key in lines[0]


@pytest.mark.slow  # a cold compile of the full default plan (about 50 s)
def test_plan_command_on_the_default_writes_figures(tmp_path):
    f = tmp_path / "s.yaml"
    f.write_text("")
    figs = tmp_path / "figs"
    p = subprocess.run(
        [sys.executable, "-m", "jaxplan", "plan", str(f), "--seed", "1", "--plot", str(figs)],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert p.returncode == 0, p.stderr
    assert "success" in p.stdout and "peak joint rate" in p.stdout
    for name in ("ee_path", "base_path", "joints", "manipulability", "torques"):
        png = figs / f"{name}.png"
        assert png.stat().st_size > 10_000
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_cloud_precision_at_its_default_keeps_the_hash_of_older_results_files(tmp_path):
    """``planner.cloud_precision`` (issue 24) at its default is the
    computation of the files written before the key existed, so their
    config hash holds and they can be resumed: smoke.yaml's hash as main at
    9174395 (before the key) computed it. float32 changes it."""
    from pathlib import Path

    from jaxplan.campaign import load_campaign

    smoke = Path(__file__).resolve().parents[1] / "campaigns" / "smoke.yaml"
    before = "04947664f9f80d7b172168833c0063372edc338bfad4126f4cc2e48be9098395"
    assert load_campaign(smoke).config_hash() == before
    import yaml

    d = yaml.safe_load(smoke.read_text())
    d["scenario"] = {"planner": {"cloud_precision": "float32"}}
    f = tmp_path / "f32.yaml"
    f.write_text(yaml.safe_dump(d))
    assert load_campaign(f).scenario.planner.cloud_precision == "float32"
    assert load_campaign(f).config_hash() != before
