"""The results store on its own, with synthetic chunks (no planning): the
file does not depend on the chunking or the order in which chunks arrive,
the retained trajectories are the lowest rows of each kind, and the journal
repairs a file whose writer was killed. The file is read through the
store's public readers only."""

import numpy as np
import pytest
from files import assert_same_file
from tiny_campaign import TINY

from jaxplan import store
from jaxplan.campaign import campaign_from_dict
from jaxplan.scenario import scenario_values

CAMP = campaign_from_dict({**TINY, "scenarios": 10, "retain": {"failures": 2, "successes": 1}})
S, G, N1 = 10, 2, TINY["scenario"]["planner"]["n_int"] + 1


def _row_outcome(row: int) -> tuple[dict, dict]:
    """What the planner would return for one row: a pure function of it."""
    r = np.random.default_rng(row)
    o = {"success": np.int8(r.random() < 0.4), "failures": np.int32(0)}
    if not o["success"]:
        o["failures"] = np.int32(1 << int(r.integers(0, 6)))
    for m in store.METRICS:
        o[m] = np.int32(r.integers(0, 50)) if m == "ik_iters" else r.normal()
    shapes = {"t_way": (N1,), "q_way": (N1, 7), "qd_way": (N1, 7), "qd_cap": (7,), "station": (3,)}
    for k in store.TRAJECTORY:
        o[k] = r.normal(size=shapes.get(k, (N1, 3)))
    base = scenario_values(CAMP.scenario)
    p = {k: r.normal(size=base[k].shape) for k in CAMP.dispersions}
    return o, p


def _chunk(g, ids):
    outs = [_row_outcome(g * S + int(i)) for i in ids]
    o = {k: np.stack([x[0][k] for x in outs]) for k in outs[0][0]}
    p = {k: np.stack([x[1][k] for x in outs]) for k in outs[0][1]}
    return o, p


def _chunks(size):
    return [(g, np.arange(s0, min(s0 + size, S))) for g in range(G) for s0 in range(0, S, size)]


def _write(path, chunks):
    store.create(path, CAMP)
    for g, ids in chunks:
        o, p = _chunk(g, ids)
        store.write_chunk(path, CAMP, g, ids, o, p, wall=0.1)
    store.finish(path)
    return path


def test_file_is_the_same_for_any_chunking_and_arrival_order(tmp_path):
    ref = _write(tmp_path / "ref.h5", _chunks(S))
    rng = np.random.default_rng(0)
    for size in (1, 3, 7):
        ch = _chunks(size)
        order = rng.permutation(len(ch))
        assert_same_file(ref, _write(tmp_path / f"c{size}.h5", [ch[i] for i in order]))


def test_retained_rows_are_the_lowest_failures_and_successes(tmp_path):
    path = _write(tmp_path / "r.h5", _chunks(3)[::-1])  # highest rows first: lower ones must replace them
    r = store.read(path)
    succ = r["scenarios/success"].astype(bool)
    assert succ.any() and (~succ).any()
    np.testing.assert_array_equal(
        store.read(path, "scenarios/success")["scenarios/success"], r["scenarios/success"]
    )
    for g in range(G):
        rows = np.arange(g * S, (g + 1) * S)
        want = np.sort(np.concatenate([rows[~succ[rows]][:2], rows[succ[rows]][:1]]))
        np.testing.assert_array_equal(r[f"trajectories/{g}/row"], want)
        for i, row in enumerate(want):
            o, _ = _row_outcome(int(row))
            for k in store.TRAJECTORY:
                np.testing.assert_array_equal(r[f"trajectories/{g}/{k}"][i], o[k], err_msg=k)


def _half_run(path, n_chunks):
    """A run stopped after n_chunks of chunks of 3, like a killed driver."""
    store.create(path, CAMP)
    for g, ids in _chunks(3)[:n_chunks]:
        o, p = _chunk(g, ids)
        store.write_chunk(path, CAMP, g, ids, o, p, wall=0.1)


def _finish(path):
    done, note = store.resume(path, CAMP)
    for g, ids in _chunks(3):
        if not done[g * S + ids].all():
            o, p = _chunk(g, ids)
            store.write_chunk(path, CAMP, g, ids, o, p, wall=0.1)
    store.finish(path)
    return note


def test_a_file_damaged_mid_write_is_rebuilt_from_the_journal(tmp_path):
    ref = _write(tmp_path / "ref.h5", _chunks(3))
    path = tmp_path / "killed.h5"
    _half_run(path, 5)
    # What a kill inside a write leaves: the marker, and a file whose bytes
    # are garbage from some offset on (here: the second half overwritten).
    (path.with_name(path.name + ".journal") / "DIRTY").write_bytes(b"")
    data = bytearray(path.read_bytes())
    data[len(data) // 2 :] = b"\xff" * (len(data) - len(data) // 2)
    path.write_bytes(bytes(data))
    with pytest.raises(store.ResultsError, match="--resume"):
        store.read(path)  # readers refuse it, with the way out
    note = _finish(path)
    assert "rebuilt from 5 journalled chunk(s)" in note
    assert_same_file(ref, path)


def test_a_journalled_chunk_not_yet_applied_is_applied(tmp_path):
    ref = _write(tmp_path / "ref.h5", _chunks(3))
    path = tmp_path / "cut.h5"
    _half_run(path, 3)
    before = path.read_bytes()
    g, ids = _chunks(3)[3]
    o, p = _chunk(g, ids)
    store.write_chunk(path, CAMP, g, ids, o, p, wall=0.1)
    path.write_bytes(before)  # the kill came after the journal entry, before the file was touched
    note = _finish(path)
    assert note and "applied 1 journalled chunk" in note
    assert_same_file(ref, path)


def test_damage_with_no_journal_gets_one_line(tmp_path):
    path = _write(tmp_path / "done.h5", _chunks(S))  # finished: no journal any more
    path.write_bytes(b"\x89HDF\r\n" + b"\x00" * 64)
    with pytest.raises(store.ResultsError) as e:
        store.resume(path, CAMP)
    msg = str(e.value)
    assert "\n" not in msg and "no journal" in msg and "--force" in msg


def test_resume_refuses_a_journal_of_another_configuration(tmp_path):
    path = tmp_path / "x.h5"
    _half_run(path, 2)
    (path.with_name(path.name + ".journal") / "DIRTY").write_bytes(b"")
    other = campaign_from_dict({**TINY, "scenarios": 10, "seed": 99})
    with pytest.raises(store.ResultsError, match="different configuration"):
        store.resume(path, other)


def test_a_swept_choice_is_stored_as_strings_and_read_back_as_them(tmp_path):
    """A sweep over a string key (``planner.sampling``) used to fail when the
    file was created (h5py has no type for NumPy's '<U7'). Its values are
    stored as UTF-8 strings, read back as ``str`` by every reader, and a
    driver of failures by their index in the campaign's list."""
    from jaxplan import report

    camp = campaign_from_dict({**TINY, "scenarios": 3, "sweep": {"planner.sampling": ["guided", "uniform"]}})
    path = tmp_path / "choice.h5"
    store.create(path, camp)
    for g in range(2):
        ids = np.arange(3)
        outs = [_row_outcome(g * 3 + int(i)) for i in ids]
        o = {k: np.stack([x[0][k] for x in outs]) for k in outs[0][0]}
        p = {k: np.stack([x[1][k] for x in outs]) for k in outs[0][1]}
        store.write_chunk(path, camp, g, ids, o, p, wall=0.1)
    store.finish(path)
    g = store.read(path, "grid/planner.sampling")["grid/planner.sampling"]
    assert g.dtype.kind == "U" and list(g) == ["guided", "uniform"]
    df = store.load(path)
    assert list(df["sweep.planner.sampling"]) == ["guided"] * 3 + ["uniform"] * 3
    assert list(df.attrs["summary"]["planner.sampling"]) == ["guided", "uniform"]
    table = report.summary_table(path)
    assert "sampling=guided" in table and "sampling=uniform" in table
    assert list(report.quantities(df)["planner.sampling"]) == [0.0] * 3 + [1.0] * 3
    assert report.compare(path, path)[1]["grid"] == 1
