"""The command line: the main job runs, and a user error is one line, exit 2."""

import subprocess
import sys
from pathlib import Path

import pytest

from jaxplan import cli

ROOT = Path(__file__).resolve().parents[1]


def test_guidance_command_reports_the_approach(capsys):
    assert cli.main(["guidance"]) == 0
    out = capsys.readouterr().out
    assert "reached station       : True" in out
    dv = float(out.split("delta-v (L1 / L2)     :")[1].split("/")[0])
    assert 0.1 < dv < 5.0


def test_python_dash_m_and_batch():
    p = subprocess.run(
        [sys.executable, "-m", "jaxplan", "guidance", "--batch", "8", "--seed", "1"],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert p.returncode == 0, p.stderr
    assert "reached station     : 8 / 8" in p.stdout
    assert "entered keep-out    : 0" in p.stdout


def test_bad_argument_is_one_line_without_traceback():
    p = subprocess.run(
        [sys.executable, "-m", "jaxplan", "guidance", "--batch", "-1"],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert p.returncode == 2
    assert "Traceback" not in p.stderr
    lines = [ln for ln in p.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and "--batch" in lines[0] and "-1" in lines[0]


@pytest.mark.slow  # the README's main job in a subprocess, cold compile (about 1 min)
def test_main_job_smoke_campaign(tmp_path):
    """The README's main job: the smoke campaign runs, writes its file, prints
    the summary, and captures in most scenarios."""
    out = tmp_path / "smoke.h5"
    p = subprocess.run(
        [sys.executable, "-m", "jaxplan", "sweep", str(ROOT / "campaigns" / "smoke.yaml"), "-o", str(out)],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert p.returncode == 0, p.stderr
    assert "24 of 24 scenarios done" in p.stdout
    from test_docs import smoke_block

    assert p.stdout == smoke_block(), "docs/getting-started.md is stale: python -m jaxplan.docgen --outputs"
    from jaxplan.store import read

    r = read(out)
    assert r["scenarios/done"].all() and r["summary/success_rate"][0] >= 0.5
    r = subprocess.run(
        [sys.executable, "-m", "jaxplan", "report", str(out), "--plots", str(tmp_path / "plots")],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert r.returncode == 0, r.stderr
    assert sorted(x.name for x in (tmp_path / "plots").iterdir()) == [
        "delta_v.png",
        "drivers.png",
        "duration.png",
        "failure_modes.png",
        "success_rate.png",
    ]
