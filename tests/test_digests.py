"""The planner's outcomes are bit-identical to those stored before issue 22's
refactor (the planner as a package of its phases): every outcome field and
every drawn value of the smoke campaign, of the first 100 Envisat-class
scenarios, and of the smoke campaign with the station held as configured
(``guidance.station_mode: fixed``, whose discarded first guidance pass the
refactor removed). The digests were computed on ``main`` at 6dd7a49, before
any change (``tests/digests.py`` says how).

A mismatch names the fields that moved. Where no numeric change is meant,
a mismatch is a defect; where one is meant, the digests are recomputed in
the same commit, with the measurement that backs the change."""

import json
import platform
from pathlib import Path

import pytest
from digests import REFERENCES, arrays, digest_of, field_digests

STORED = json.loads((Path(__file__).parent / "data" / "outcome-digests.json").read_text())


def _check(name):
    if platform.machine() not in ("x86_64", "AMD64"):
        pytest.skip(f"digests were recorded on x86-64; XLA rounds for this host ({platform.machine()})")
    a = arrays(name)
    moved = sorted(k for k, v in field_digests(a).items() if STORED[name]["fields"].get(k) != v)
    assert sorted(a) == sorted(STORED[name]["fields"]), "the outcome's fields changed"
    assert not moved, f"{name}: these arrays moved: {moved}"
    assert digest_of(a) == STORED[name]["digest"]


def test_smoke_outcomes_are_bit_identical_to_before_the_refactor():
    _check("smoke")


@pytest.mark.slow
@pytest.mark.parametrize("name", [n for n in REFERENCES if n != "smoke"])
def test_envisat_and_fixed_station_outcomes_are_bit_identical(name):
    _check(name)
