"""The planner's outcomes are bit-identical to those of the reference
commit (``tests/digests.REFERENCE_COMMIT``): every outcome field and every
drawn value of the smoke campaign, of the first 100 Envisat-class
scenarios, and of the smoke campaign with the station held as configured
(``guidance.station_mode: fixed``). The references were those of 6dd7a49
(before issue 22's refactor) until issue 24's changes moved the
arithmetic's last bits, each paired on thousands of scenarios first; they
are now those of ``REFERENCE_COMMIT`` (``tests/digests.py`` says which
changes, and how the references are kept per host family). The default run
checks the sweep tests' tiny campaign the same way
(``tests/test_sweep.py``, which compiles its program anyway).

A mismatch names the fields that moved. Where no numeric change is meant,
a mismatch is a defect; where one is meant, the digests are recomputed in
the same commit, with the measurement that backs the change."""

import pytest
from digests import REFERENCES, assert_unchanged

pytestmark = pytest.mark.slow  # a full-size planner program each: about a minute of compilation


@pytest.mark.parametrize("name", [n for n in REFERENCES if n != "tiny"])
def test_smoke_envisat_and_fixed_station_outcomes_are_bit_identical(name):
    assert_unchanged(name)
