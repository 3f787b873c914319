"""Comparing two results files through the store's reader."""

from jaxplan.store import read


def assert_same_file(pa, pb):
    """Every dataset of the two files, ``/trajectories`` included, has the same
    dtype, shape and bytes (NaN included), except the ``wall`` columns."""
    ra, rb = read(pa), read(pb)
    assert ra.keys() == rb.keys(), sorted(set(ra) ^ set(rb))
    for k in ra:
        if "wall" in k:
            continue
        assert ra[k].dtype == rb[k].dtype and ra[k].shape == rb[k].shape, k
        assert ra[k].tobytes() == rb[k].tobytes(), k
