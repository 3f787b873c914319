"""Campaign runs: bit-identical files whatever the chunking or an
interruption, the summary against the rows, the stored parameters against a
re-plan, the results file's refusals. The file is read through the store's
public readers only (``store.read``, ``store.attributes``, ``load``)."""

import io
import os
import signal
import subprocess
import sys
import time

import h5py
import jax
import numpy as np
import pytest
import yaml
from compile_count import count_compiles
from digests import assert_unchanged
from files import assert_same_file
from scipy.stats import binomtest
from tiny_campaign import TINY

from jaxplan import cli, dispersions, planner, program
from jaxplan.campaign import campaign_from_dict
from jaxplan.progress import Progress
from jaxplan.scenario import plan_inputs
from jaxplan.store import ResultsError, attributes, load, read, scenario_of_row
from jaxplan.sweep import run_sweep

CAMPAIGN = TINY


def _quiet():
    return io.StringIO()


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    d = tmp_path_factory.mktemp("sweep")
    camp = campaign_from_dict(CAMPAIGN)
    a = run_sweep(camp, d / "chunk3.h5", chunk=3, stream=_quiet())
    b = run_sweep(camp, d / "chunk7.h5", chunk=7, stream=_quiet())
    return camp, a, b, d


def test_files_are_bit_identical_for_chunk_sizes_3_and_7(runs):
    """Chunks of 3 and of 7 (which straddles the grid points' boundary and
    finishes the retained sets in another order): every dataset, the
    trajectories included, is the same to the bit."""
    camp, a, b, _ = runs
    assert_same_file(a, b)
    r = read(a)
    assert r["scenarios/done"].all() and len(r["scenarios/done"]) == 12
    assert {"scenarios/params/chaser.r0", "scenarios/params/target.q0", "scenarios/delta_v"} <= set(r)
    assert {"trajectories/0/q_way", "trajectories/1/row", "summary/n_done"} <= set(r)
    assert not a.with_name(a.name + ".journal").exists()  # a finished file keeps no journal


def test_summary_equals_what_the_rows_imply(runs):
    _, a, _, _ = runs
    r = read(a)
    gi, succ, fl = r["scenarios/grid_index"], r["scenarios/success"].astype(bool), r["scenarios/failures"]
    at = attributes(a, "scenarios/failures")
    bits, serious = yaml.safe_load(at["failure_bits"]), yaml.safe_load(at["serious"])
    for g in range(2):
        m = gi == g
        n, k = int(m.sum()), int(succ[m].sum())
        assert r["summary/n_done"][g] == n
        assert r["summary/success_rate"][g] == pytest.approx(k / n)
        ci = binomtest(k, n).proportion_ci(confidence_level=0.95, method="wilson")
        assert r["summary/success_ci_low"][g] == pytest.approx(ci.low, abs=1e-9)
        assert r["summary/success_ci_high"][g] == pytest.approx(ci.high, abs=1e-9)
        ser = sum(1 for x in fl[m] if any(x & bits[s] for s in serious))
        assert r["summary/serious_rate"][g] == pytest.approx(ser / n)
        for name, bit in bits.items():
            assert r[f"summary/count/{name}"][g] == int(((fl[m] & bit) != 0).sum()), name
    # Powers of two, one per mode, as SPEC §2.5.
    assert sorted(bits.values()) == [1 << i for i in range(len(bits))]


def test_a_success_never_carries_a_serious_bit(runs):
    _, a, _, _ = runs
    r = read(a)
    succ, fl = r["scenarios/success"].astype(bool), r["scenarios/failures"]
    assert not np.any(succ & ((fl & planner.SERIOUS) != 0))
    assert np.all(~succ == ((fl & planner.SERIOUS) != 0))


@pytest.mark.slow  # compiles a second, unbatched planner program (about a minute)
def test_stored_params_are_what_the_planner_used(runs):
    """Re-plan rows one at a time from the stored values (a separate,
    unbatched program): same outcome. And the stored draws follow their
    distributions' supports."""
    camp, a, _, _ = runs
    r = read(a)
    r0, w, q = (r[f"scenarios/params/{k}"] for k in ("chaser.r0", "target.omega0", "target.q0"))
    assert np.all((np.linalg.norm(r0, axis=1) >= 30) & (np.linalg.norm(r0, axis=1) <= 60))
    assert np.all((np.linalg.norm(w, axis=1) >= 0.0087) & (np.linalg.norm(w, axis=1) <= 0.047))
    np.testing.assert_allclose(np.linalg.norm(q, axis=1), 1.0, atol=1e-12)
    assert len(np.unique(r0[:, 0])) == len(r0)  # every scenario its own draw
    plan = jax.jit(planner.plan, static_argnums=2)
    for row in (0, 7, 11):
        s = scenario_of_row(camp, a, row)
        g, sid = int(r["scenarios/grid_index"][row]), int(r["scenarios/scenario_index"][row])
        p, st = plan_inputs(s)
        np.testing.assert_array_equal(np.asarray(p.guidance.r0), r0[row])
        assert float(p.guidance.k_p) == CAMPAIGN["sweep"]["guidance.k_p"][g]
        # The benchmarks' rebuild of a scenario from its ids alone draws what the file holds
        # (compiled, as the sweep draws: op by op the shell's draw can differ in the last bit).
        p_ids, key_ids, _ = jax.jit(lambda i, g=g: program.scenario_params(camp, camp.grid()[g], i, g))(sid)
        np.testing.assert_array_equal(np.asarray(p_ids.guidance.r0), r0[row])
        np.testing.assert_array_equal(np.asarray(p_ids.omega0), w[row])
        assert float(p_ids.guidance.k_p) == CAMPAIGN["sweep"]["guidance.k_p"][g]
        np.testing.assert_array_equal(
            jax.random.key_data(key_ids),
            jax.random.key_data(dispersions.planner_key(dispersions.scenario_key(camp.seed, g, sid))),
        )
        o = plan(p, dispersions.planner_key(dispersions.scenario_key(camp.seed, g, sid)), st)
        assert int(o.failures) == int(r["scenarios/failures"][row])
        for m in ("delta_v", "t_arrival", "t_capture", "pos_error", "min_clearance", "ik_residual"):
            np.testing.assert_allclose(
                float(getattr(o, m)), r[f"scenarios/{m}"][row], rtol=1e-7, atol=1e-9, err_msg=m
            )


def test_trajectories_are_the_lowest_rows_of_each_kind(runs):
    """/trajectories/<g> holds the retain.failures lowest-row failures and the
    retain.successes lowest-row successes of grid point g, in row order,
    with the rows' own failure bits and stations."""
    camp, a, _, _ = runs
    r = read(a)
    succ = r["scenarios/success"].astype(bool)
    for g in range(2):
        rows = np.arange(g * 6, g * 6 + 6)
        want = np.sort(
            np.concatenate(
                [rows[~succ[rows]][: camp.retain["failures"]], rows[succ[rows]][: camp.retain["successes"]]]
            )
        )
        got = r[f"trajectories/{g}/row"]
        np.testing.assert_array_equal(got, want)
        np.testing.assert_array_equal(r[f"trajectories/{g}/success"].astype(bool), succ[got])
        np.testing.assert_array_equal(r[f"trajectories/{g}/failures"], r["scenarios/failures"][got])
        np.testing.assert_array_equal(r[f"trajectories/{g}/station"], r["scenarios/station"][got])
        assert r[f"trajectories/{g}/q_way"].shape == (len(got), camp.scenario.planner.n_int + 1, 7)


def test_load_returns_the_table(runs):
    _, a, _, _ = runs
    df = load(a)
    assert len(df) == 12 and df["done"].all()
    assert {"success", "delta_v", "sweep.guidance.k_p", "params.chaser.r0[0]", "IK_FAILED"} <= set(df.columns)
    np.testing.assert_array_equal(df["delta_v"].to_numpy(), read(a)["scenarios/delta_v"])
    assert len(df.attrs["summary"]) == 2


def test_existing_file_is_refused_and_left_untouched(runs, tmp_path):
    camp, a, _, _ = runs
    before = a.read_bytes()
    with pytest.raises(ResultsError, match="exists"):
        run_sweep(camp, a, stream=_quiet())
    assert a.read_bytes() == before


def test_resume_with_a_changed_config_is_refused(runs, tmp_path):
    camp, a, _, _ = runs
    other = campaign_from_dict({**CAMPAIGN, "seed": 12})
    before = a.read_bytes()
    with pytest.raises(ResultsError, match="different configuration"):
        run_sweep(other, a, resume=True, stream=_quiet())
    assert a.read_bytes() == before


@pytest.mark.slow  # two fresh compilations of the planner (about 1.3 min)
def test_one_program_per_static_structure_and_no_recompile_between_chunks(tmp_path):
    # A batch width no other test uses, so that nothing is cached yet.
    camp = campaign_from_dict({**CAMPAIGN, "batch": 3, "sweep": {"guidance.k_p": [0.01, 0.02, 0.03]}})
    with count_compiles() as cc:
        run_sweep(camp, tmp_path / "a.h5", chunk=2, stream=_quiet())  # 9 chunks, 3 grid points
    assert cc.count("one") == 1, cc.names
    camp2 = campaign_from_dict({**CAMPAIGN, "batch": 3, "sweep": {"planner.n_samples": [8, 12]}})
    with count_compiles() as cc:
        run_sweep(camp2, tmp_path / "b.h5", chunk=2, stream=_quiet())
    assert cc.count("one") == 1, cc.names  # n_samples = 8 is the program above


STOPPED = {**CAMPAIGN, "scenarios": 4, "stop": {"ci_half_width": 0.25, "max_scenarios": 24}}


class _SigintAfter(io.StringIO):
    """A progress stream that sends this process SIGINT after n chunk lines:
    an interruption in the middle of a real run, in process."""

    def __init__(self, n):
        super().__init__()
        self.n = n

    def write(self, s):
        if s.startswith("chunk "):
            self.n -= 1
            if self.n == 0:
                os.kill(os.getpid(), signal.SIGINT)
        return super().write(s)


def test_stopping_rule_runs_are_bit_identical_for_chunks_and_resume(tmp_path):
    """A real sweep under a stopping rule (blocks of 4 up to 24): the same file
    for --chunk 3 and 7 and after an interruption and resume; each grid point
    stops at a block boundary, with its reason in the summary."""
    from jaxplan.sweep import SweepInterrupted

    camp = campaign_from_dict(STOPPED)
    a = run_sweep(camp, tmp_path / "c3.h5", chunk=3, stream=_quiet())
    b = run_sweep(camp, tmp_path / "c7.h5", chunk=7, stream=_quiet())
    assert_same_file(a, b)
    with pytest.raises(SweepInterrupted):
        run_sweep(camp, tmp_path / "r.h5", chunk=3, stream=_SigintAfter(2))
    assert 0 < read(tmp_path / "r.h5")["scenarios/done"].sum() < read(a)["scenarios/done"].sum()
    assert_same_file(a, run_sweep(camp, tmp_path / "r.h5", chunk=5, resume=True, stream=_quiet()))
    r = read(a)
    done, succ = r["scenarios/done"].astype(bool).reshape(2, 24), r["scenarios/success"].reshape(2, 24)
    for g in range(2):
        n = int(r["summary/stop_n"][g])
        assert done[g].sum() == n and done[g, :n].all() and n % 4 == 0
        lo, hi = binomtest(int(succ[g, :n].sum()), n).proportion_ci(method="wilson")
        if r["summary/stop_reason"][g] == 1:  # met: the interval is narrow enough, and was not a block before
            assert (hi - lo) / 2 <= 0.25
            k4 = int(succ[g, : n - 4].sum())
            lo4, hi4 = binomtest(k4, n - 4).proportion_ci(method="wilson") if n > 4 else (0, 1)
            assert (hi4 - lo4) / 2 > 0.25
        else:
            assert r["summary/stop_reason"][g] == 3 and n == 24
    assert (r["summary/stop_reason"] == 1).any()
    table = cli_table(a)
    assert "stopped" in table and "met at" in table and "of at most 48 scenarios done" in table


def cli_table(path):
    from jaxplan.report import summary_table

    return summary_table(path)


def test_progress_bar_on_a_terminal_and_lines_otherwise():
    class Tty(io.StringIO):
        def isatty(self):
            return True

    t = Tty()
    p = Progress(10, 0, t)
    p.start(3)
    p.update(4, 3, "1/3")
    p.close()
    out = t.getvalue()
    assert out.startswith("\rcompiling") is False and "compiling or loading" in out
    assert "\r[" in out and "4/10" in out and "scen/s" in out and "ETA" in out and "75.0%" in out
    plain = io.StringIO()
    p = Progress(10, 0, plain)
    p.start(3)
    p.update(4, 3, "1/3")
    first, line = plain.getvalue().splitlines()
    assert "compiling or loading" in first
    assert "\r" not in line and "4/10 done" in line and "ETA" in line


def test_rate_and_eta_leave_out_compilation(monkeypatch):
    """A first chunk of 2 scenarios that took 20 s, 18 of them compiling: 1
    scenario/s and an ETA of 8 s for the 8 left, not 80 s (and HH:MM:SS from
    a minute up). Dask workers
    compile side by side, so there the longest compilation counts."""
    import jaxplan.progress as pg

    clock = [100.0]
    monkeypatch.setattr(pg.time, "perf_counter", lambda: clock[0])
    out = io.StringIO()
    p = Progress(10, 0, out)
    clock[0] = 120.0
    p.update(2, 1, "1/5", compile_s=18.0)
    assert "1.0 scenarios/s" in out.getvalue() and "ETA 8.0 s" in out.getvalue()
    out = io.StringIO()
    clock[0] = 100.0
    p = Progress(10, 0, out, parallel_compile=True)
    clock[0] = 120.0
    p.update(2, 1, "1/5", compile_s=18.0)
    p.update(2, 1, "2/5", compile_s=17.0)  # the other worker, compiling at the same time
    assert out.getvalue().splitlines()[-1].split(", ")[1] == "2.0 scenarios/s"
    out = io.StringIO()
    clock[0] = 100.0
    p = Progress(1000, 0, out)
    clock[0] = 110.0
    p.update(10, 1, "1/100")
    assert "ETA 00:16:30" in out.getvalue()


def test_corrupt_or_missing_results_file_gets_a_message(tmp_path, capsys):
    bad = tmp_path / "bad.h5"
    bad.write_bytes(b"not an hdf5 file at all" * 10)
    for argv in (["report", str(bad)], ["report", str(tmp_path / "missing.h5")]):
        assert cli.main(argv) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and err[0].startswith("jaxplan: error:") and "Traceback" not in err[0]
    camp_file = tmp_path / "c.yaml"
    camp_file.write_text(yaml.safe_dump({**CAMPAIGN, "output": str(bad)}))
    assert cli.main(["sweep", str(camp_file), "--resume"]) == 2
    err = capsys.readouterr().err
    assert "not a readable HDF5 file" in err and "Traceback" not in err
    assert bad.read_bytes() == b"not an hdf5 file at all" * 10
    assert cli.main(["sweep", str(camp_file), "--resume", "-o", str(tmp_path / "gone.h5")]) == 2
    assert "no such results file" in capsys.readouterr().err
    assert not (tmp_path / "gone.h5").exists()
    # An HDF5 file that is not a jaxplan results file.
    other = tmp_path / "other.h5"
    with h5py.File(other, "w") as f:
        f["x"] = 1
    assert cli.main(["report", str(other)]) == 2
    assert "not a jaxplan results file" in capsys.readouterr().err


@pytest.mark.slow  # two cold compilations in subprocesses per signal (about 1.5 min each)
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_signal_then_resume_is_bit_identical(runs, tmp_path, sig):
    """A real SIGINT/SIGTERM to a real `jaxplan sweep` subprocess: the file
    keeps the finished chunks, and --resume completes it to the same bits."""
    _, a, _, _ = runs
    camp_file = tmp_path / "c.yaml"
    out = tmp_path / "interrupted.h5"
    camp_file.write_text(yaml.safe_dump({**CAMPAIGN, "output": str(out)}))
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    proc = subprocess.Popen(
        [sys.executable, "-m", "jaxplan", "sweep", str(camp_file), "--chunk", "1"],
        stderr=subprocess.PIPE,
        stdout=subprocess.PIPE,
        text=True,
        env=env,
    )
    t0 = time.time()
    for line in proc.stderr:
        if line.startswith("chunk 1/"):
            proc.send_signal(sig)
            break
        assert time.time() - t0 < 300, "no chunk written"
    rest = proc.stderr.read()
    rc = proc.wait(timeout=300)
    assert rc == 130, rest
    assert "interrupted" in rest and "Traceback" not in rest
    n_done = int(read(out)["scenarios/done"].sum())
    assert 1 <= n_done < 12
    r = subprocess.run(
        [sys.executable, "-m", "jaxplan", "sweep", str(camp_file), "--resume"],
        capture_output=True,
        text=True,
        env=env,
    )
    assert r.returncode == 0, r.stderr
    assert_same_file(out, a)


BAD_CASES = [
    ({"scenario": {"planner": {"n_smaples": 8}}}, "scenario.planner.n_smaples", "did you mean 'n_samples'"),
    ({"scenario": {"chaser": {"mass": "heavy"}}}, "scenario.chaser.mass", "expected a number"),
    ({"scenario": {"chaser": {"mass": -5.0}}}, "scenario.chaser.mass", "must be > 0"),
    ({"scenario": {"arm": {"q_min": [0.5] * 7, "q_max": [0.1] * 7}}}, "scenario.arm.q_min[0]", "must be <"),
    ({"scenario": {"planner": {"n_samples": 0}}}, "scenario.planner.n_samples", "must be >= 1"),
    ({"scenario": {"guidance": {"dt": 0.0}}}, "scenario.guidance.dt", "must be > 0"),
    (
        {"scenario": {"target": {"inertia": [[1, 0, 0], [0, -2, 0], [0, 0, 3]]}}},
        "scenario.target.inertia",
        "positive definite",
    ),
    ({"scenario": {"guidance": {"station": [0.0, -30.0, 0.0]}}}, "scenario.guidance.station", "reach"),
    ({"sweep": {"planner.n_samples": [8, 0]}}, "sweep.planner.n_samples[1]", "must be >= 1"),
    (
        {"dispersions": {"planner.dt_int": {"dist": "uniform", "low": 1, "high": 2}}},
        "dispersions.planner.dt_int",
        "sweep",
    ),
    (
        {"dispersions": {"chaser.r0": {"dist": "shell", "radius": [60, 30]}}},
        "dispersions.chaser.r0.radius",
        "low",
    ),
    (
        {"dispersions": {"target.q0": {"dist": "rotaton"}}},
        "dispersions.target.q0.dist",
        "unknown distribution",
    ),
    ({"scenarios": 0}, "scenarios", "must be >= 1"),
    ({"seeds": 1}, "seeds", "did you mean 'seed'"),
    (
        {"dispersions": {"arm.qddd_max": {"dist": "uniform", "low": [0.05] * 7, "high": [0.2] * 7}}},
        "dispersions.arm.qddd_max",
        "jerk limit the scenario does not have",
    ),
    (
        {
            "scenario": {"chaser": {"mode": "free-floating"}},
            "knowledge": {"target.omega0": {"dist": "normal", "mean": [0, 0, 0], "std": [1e-4, 1e-4, 1e-4]}},
        },
        "knowledge",
        "free-floating",
    ),
]


@pytest.mark.parametrize("change,key,why", BAD_CASES, ids=[c[1] for c in BAD_CASES])
def test_bad_campaigns_get_one_message_and_no_file(change, key, why, tmp_path, capsys):
    out = tmp_path / "never.h5"
    camp = {**CAMPAIGN, "output": str(out), **change}
    if "scenario" in change:
        camp["scenario"] = {**CAMPAIGN["scenario"], **change["scenario"]}
    f = tmp_path / "bad.yaml"
    f.write_text(yaml.safe_dump(camp))
    for cmd in ("sweep", "validate"):
        assert cli.main([cmd, str(f)]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1, err
        assert key in err[0] and why in err[0] and "Traceback" not in err[0], err[0]
    assert not out.exists() and not list(tmp_path.glob("*.h5*"))


def test_tiny_campaign_outcomes_are_bit_identical_to_the_reference_commit():
    """Every outcome field and drawn value of grid point 0 equals its digest
    from tests/digests.REFERENCE_COMMIT (issue 22's refactor was checked
    this way against 6dd7a49; issue 24's IK products and shared gain table
    moved the reference; the smoke and Envisat-class references are checked
    in tests/test_digests.py)."""
    assert_unchanged("tiny")


def test_while_compiling_the_progress_says_so_with_the_seconds(monkeypatch):
    """Before the first chunk, a line every TICK_S seconds (not a terminal)
    says that the program is still compiling and how long it has been; the
    first chunk stops them."""
    import time as _time

    import jaxplan.progress as pg

    monkeypatch.setattr(pg, "TICK_S", 0.05)
    out = io.StringIO()
    p = Progress(10, 0, out)
    p.start(2)
    _time.sleep(0.3)
    p.update(5, 5, "1/2")
    n_ticks = out.getvalue().count("still compiling")
    _time.sleep(0.2)
    lines = out.getvalue().splitlines()
    assert lines[0].endswith("compiling or loading the planner program")
    ticks = [ln for ln in lines if ln.startswith("still compiling or loading the planner program: ")]
    assert len(ticks) >= 2 and all(ln.endswith(" s elapsed") for ln in ticks)
    assert "chunk 1/2" in lines[-1] and out.getvalue().count("still compiling") == n_ticks
    p.close()
