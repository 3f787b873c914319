"""`--executor dask` on a real LocalCluster (2 spawned workers, one thread
each): the file is bit-identical to the local executor's, the retained
trajectories included (chunks finish in another order there)."""

import io

import pytest

pytest.importorskip("dask.distributed")

from files import assert_same_file  # noqa: E402
from tiny_campaign import TINY  # noqa: E402

from jaxplan.campaign import campaign_from_dict  # noqa: E402
from jaxplan.sweep import run_sweep  # noqa: E402

CAMPAIGN = {**TINY, "seed": 5}  # a seed of its own: nothing cached from test_sweep


@pytest.mark.slow  # two spawned workers compile the planner cold (about 2.5 min)
def test_dask_local_cluster_is_bit_identical_to_local(tmp_path):
    camp = campaign_from_dict(CAMPAIGN)
    a = run_sweep(camp, tmp_path / "local.h5", chunk=3, stream=io.StringIO())
    b = run_sweep(camp, tmp_path / "dask.h5", chunk=3, stream=io.StringIO(), executor="dask", n_workers=2)
    assert_same_file(a, b)  # every dataset, /trajectories included, except wall_s
    # Under a stopping rule the chunks are submitted block by block as they finish.
    stopped = campaign_from_dict(
        {**CAMPAIGN, "scenarios": 4, "stop": {"ci_half_width": 0.25, "max_scenarios": 24}}
    )
    a = run_sweep(stopped, tmp_path / "local-stop.h5", chunk=3, stream=io.StringIO())
    b = run_sweep(
        stopped, tmp_path / "dask-stop.h5", chunk=3, stream=io.StringIO(), executor="dask", n_workers=2
    )
    assert_same_file(a, b)


def test_resolved_config_rebuilds_the_same_campaign():
    """Workers rebuild the campaign from the resolved YAML: same hash, same grid."""
    import yaml

    camp = campaign_from_dict(CAMPAIGN)
    again = campaign_from_dict(yaml.safe_load(camp.resolved_yaml()))
    assert again.config_hash() == camp.config_hash()
    assert [g.scenario for g in again.grid()] == [g.scenario for g in camp.grid()]
