"""The settled beds shipped with the package (issue 11, the first run of a new user).

The default bed of each preset and its validation bed are stored in ``python/grains/testbed/beds/``
under their cache keys, so the Quick start's first run (and ``grains validate-bed``) loads them
instead of settling for minutes. These tests say when the files no longer match the settling
code (re-make them with ``./dev ship-beds``).
"""

from __future__ import annotations

import numpy as np
import pytest

testbed = pytest.importorskip(
    "grains.testbed", reason="extension built without the 'testbed' feature", exc_type=ImportError
)

from grains import _grains  # noqa: E402
from grains.testbed import MATERIALS, GranularBed  # noqa: E402
from grains.testbed._bed import SHIPPED_BEDS_DIR, shipped_beds  # noqa: E402
from grains.testbed.validation import FULL, QUICK  # noqa: E402

pytestmark = pytest.mark.usefixtures("isolated_bed_cache")


SHIPPED = shipped_beds()


def _label(bed: GranularBed) -> str:
    return f"{bed.material.name}-{bed.size_m[0] * 100:g}cm"


def test_the_shipped_set_is_each_presets_default_and_validation_bed():
    default = {GranularBed(material=m)._cache_file_name() for m in MATERIALS}
    for profile in (QUICK, FULL):  # both profiles' checks probe the same bed, made as validation.run makes it
        valid = {profile.bed(MATERIALS[m])._cache_file_name() for m in MATERIALS}
        assert {b._cache_file_name() for b in SHIPPED} == default | valid
    assert len(default | valid) == 2 * len(MATERIALS)


@pytest.mark.parametrize("bed", SHIPPED, ids=_label)
def test_each_shipped_bed_is_there_for_the_current_physics(bed):
    path = SHIPPED_BEDS_DIR / bed._cache_file_name()
    assert path.exists(), f"no shipped bed for {_label(bed)} under the current settings: run ./dev ship-beds"
    # No stale file stays behind.
    assert {p.name for p in SHIPPED_BEDS_DIR.glob("bed-*.npz")} == {b._cache_file_name() for b in SHIPPED}
    loaded = bed._read_bed_file(path)
    assert loaded is not None and loaded.n_grains > 1000
    # Compact: float32 grains, compressed.
    assert path.stat().st_size < 40 * loaded.n_grains


def test_a_shipped_bed_loads_without_settling(tmp_path):
    import time

    t0 = time.monotonic()
    bed = GranularBed(material="soybean").settle()
    assert time.monotonic() - t0 < 5.0  # settling it takes minutes
    assert bed.n_grains_ > 1000


def test_a_damaged_shipped_file_is_not_used(tmp_path):
    bad = tmp_path / "bed.npz"
    bad.write_bytes(b"PK\x03\x04 not a zip")
    assert GranularBed(material="soybean")._read_bed_file(bad) is None


@pytest.mark.slow
@pytest.mark.parametrize("bed", SHIPPED, ids=_label)
def test_the_shipped_bed_is_the_settling_codes_bit_for_bit(bed):
    _assert_settled_anew_bit_for_bit(bed, bed._read_bed_file(SHIPPED_BEDS_DIR / bed._cache_file_name()))


def _assert_settled_anew_bit_for_bit(bed, stored):
    """The settled bed ``stored`` is what settling ``bed`` now gives, grain for grain; returns
    the fresh one."""
    fresh = _grains.SettledBed.settle(**bed._spec_kwargs())
    for a, b in zip(stored.grains(), fresh.grains(), strict=True):
        np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(stored.shapes(), fresh.shapes())
    assert stored.settle_steps == fresh.settle_steps
    return fresh


def test_a_stored_test_bed_is_the_settling_codes_bit_for_bit():
    # The tests load the beds they use from tests/beds (conftest.TEST_BEDS_DIR). Their names are
    # their cache keys, so after a change of the physics none is found here: store them again.
    from conftest import TEST_BEDS_DIR

    bed = GranularBed(material="sand", size_m=(0.08, 0.06, 0.05), fill_height_m=0.035)  # test_testbed's SMALL
    path = TEST_BEDS_DIR / bed._cache_file_name()
    assert path.exists(), "the test beds were stored for other physics: run ./dev test-beds"
    stored = bed._read_bed_file(path)
    fresh = _assert_settled_anew_bit_for_bit(bed, stored)
    assert stored.final_max_speed_m_s == fresh.final_max_speed_m_s
