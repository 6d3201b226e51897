"""The threads the test bed steps on: a speed setting that leaves the physics bit for bit alone."""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest

testbed = pytest.importorskip("grains.testbed", reason="the extension was built without the testbed feature")

from grains import InvalidInputError  # noqa: E402
from grains._threads import share_of_cores  # noqa: E402
from grains.experiments.study import make_executor  # noqa: E402
from grains.testbed import GranularBed  # noqa: E402

pytestmark = pytest.mark.usefixtures("isolated_bed_cache")


@pytest.fixture
def restore_threads():
    before = testbed.threads()
    yield
    testbed.set_threads(before)


def _settle_and_probe():
    small = {"size_m": (0.07, 0.05, 0.045), "fill_height_m": 0.022, "sim": {"max_settle_steps": 1000}}
    bed = GranularBed(seed=3, cache=False, **small)
    bed.settle()
    x = np.linspace(0.02, 0.035, 25)
    log = bed.run_probe(np.c_[x, np.full_like(x, 0.025)], depth_m=0.012, progress=False, stop_on_contact=False)
    return bed.grains_(), log.force_xy_n


@pytest.mark.usefixtures("restore_threads")
def test_a_bed_settles_and_probes_bit_for_bit_alike_on_one_and_two_threads():
    testbed.set_threads(1)
    assert testbed.threads() == 1
    grains_1, force_1 = _settle_and_probe()
    testbed.set_threads(2)
    assert testbed.threads() == 2
    grains_2, force_2 = _settle_and_probe()
    for a, b in zip(grains_1, grains_2, strict=True):
        np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(force_1, force_2)
    assert np.abs(force_1).max() > 0.01  # the probe felt the grains: the comparison is not of zeros


@pytest.mark.usefixtures("restore_threads")
@pytest.mark.parametrize("bad", [0, -1, 257, 1.5, True, "two", None])
def test_a_bad_number_of_threads_is_refused_and_the_setting_kept(bad):
    testbed.set_threads(2)
    with pytest.raises(InvalidInputError, match="threads"):
        testbed.set_threads(bad)
    assert testbed.threads() == 2


def _threads_in_a_fresh_interpreter(value: str) -> subprocess.CompletedProcess[str]:
    env = {**os.environ, testbed.THREADS_ENV: value}
    code = "import grains.testbed as t; print(t.threads())"
    return subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=120)


def test_the_environment_sets_the_threads_and_a_bad_value_is_a_clear_error():
    ok = _threads_in_a_fresh_interpreter("3")
    assert ok.returncode == 0, ok.stderr
    assert ok.stdout.strip() == "3"
    bad = _threads_in_a_fresh_interpreter("many")
    assert bad.returncode != 0
    assert "GRAINS_TESTBED_THREADS must be a whole number of threads" in bad.stderr


def test_parallel_workers_get_a_share_of_the_cores():
    cores = len(os.sched_getaffinity(0))
    assert share_of_cores(1) == cores
    assert share_of_cores(cores) == 1
    assert share_of_cores(10 * cores) == 1
    ex, close = make_executor(workers=2)
    try:
        got = {ex.submit(testbed.threads).result(timeout=120) for _ in range(4)}
    finally:
        close()
    assert got == {share_of_cores(2)}
