"""`--executor dask` on a real LocalCluster (2 spawned workers, one thread
each): the rows are bit-identical to the local executor's."""

import io

import h5py
import pytest

pytest.importorskip("dask.distributed")

from tiny_campaign import TINY  # noqa: E402

from jaxplan.campaign import campaign_from_dict  # noqa: E402
from jaxplan.sweep import run_sweep  # noqa: E402

CAMPAIGN = {**TINY, "seed": 5}  # a seed of its own: nothing cached from test_sweep


def _rows(path):
    out = {}
    with h5py.File(path) as f:
        f["scenarios"].visititems(
            lambda n, o: (
                out.__setitem__(n, o[...].tobytes())
                if isinstance(o, h5py.Dataset) and "wall" not in n
                else None
            )
        )
        summary = {k: f["summary"][k][...].tobytes() for k in ("n_done", "success_rate")}
    return out, summary


@pytest.mark.slow  # two spawned workers compile the planner cold (about 2.5 min)
def test_dask_local_cluster_is_bit_identical_to_local(tmp_path):
    camp = campaign_from_dict(CAMPAIGN)
    a = run_sweep(camp, tmp_path / "local.h5", chunk=3, stream=io.StringIO())
    b = run_sweep(camp, tmp_path / "dask.h5", chunk=3, stream=io.StringIO(), executor="dask", n_workers=2)
    ra, sa = _rows(a)
    rb, sb = _rows(b)
    assert ra.keys() == rb.keys()
    for k in ra:
        assert ra[k] == rb[k], k
    assert sa == sb


def test_resolved_config_rebuilds_the_same_campaign():
    """Workers rebuild the campaign from the resolved YAML: same hash, same grid."""
    import yaml

    camp = campaign_from_dict(CAMPAIGN)
    again = campaign_from_dict(yaml.safe_load(camp.resolved_yaml()))
    assert again.config_hash() == camp.config_hash()
    assert [g.scenario for g in again.grid()] == [g.scenario for g in camp.grid()]
