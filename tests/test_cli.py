"""The command line: the main job runs, and a user error is one line, exit 2."""

import subprocess
import sys

from jaxplan import cli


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
