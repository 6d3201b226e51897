"""The test bed as a rig: the loop gives the log GranularBed.run_probe gives."""

from __future__ import annotations

import numpy as np
import pytest

import grains
from grains.rig import log_force_xy, make_detector, probe, sim_rig

testbed = pytest.importorskip("grains.testbed")
pytestmark = pytest.mark.usefixtures("isolated_bed_cache")

SMALL = {"size_m": (0.08, 0.06, 0.05), "fill_height_m": 0.035}


def test_loop_on_the_test_bed_equals_run_probe():
    bed = testbed.GranularBed(
        seed=2,
        objects=[testbed.BuriedCylinder(center_xy_m=(0.062, 0.03), radius_m=0.008, top_depth_m=0.005)],
        **SMALL,
    )
    cal = grains.Calibration.for_material("sand")
    path = np.column_stack([np.linspace(0.025, 0.06, 90), np.full(90, 0.03)])
    det_a = grains.ForceThresholdDetector(threshold_n=1e9)
    det_b = grains.ForceThresholdDetector(threshold_n=1e9)
    a = bed.run_probe(path, depth_m=0.02, detector=det_a, noise_std_n=0.05, noise_seed=3, progress=False)
    rig = sim_rig(bed, noise_std_n=0.05, noise_seed=3)
    b = probe(rig, cal, None, None, 0.02, path_xy=path, detector=det_b, zero_s=0.0, progress=False)
    assert len(a) == len(b) and a.contact_index == b.contact_index and a.stop_index == b.stop_index
    for name in ("t_s", "xy_m", "force_z_n", "gap_m", "z", "dynamic_grains"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
    np.testing.assert_array_equal(log_force_xy(a), log_force_xy(b))
    assert list(a.state) == list(b.state)
    assert b.collided == a.collided and b.meta["objects"] == a.meta["objects"]
    assert b.meta["loop"]["realtime"] is False


def test_loop_on_the_test_bed_with_the_calibration_detector(tmp_path):
    bed = testbed.GranularBed(seed=2, **SMALL)
    cal = grains.Calibration.for_material("sand")
    path = cal.trajectory().sample_positions((0.015, 0.03), (0.025, 0.03))[:80]
    a = bed.run_probe(path, depth_m=0.02, detector=make_detector(cal), progress=False)
    b = probe(sim_rig(bed), cal, None, None, 0.02, path_xy=path, progress=False)  # zeroed at rest (offset 0)
    np.testing.assert_array_equal(log_force_xy(a), log_force_xy(b))
    assert list(a.state) == list(b.state)
    b.save(tmp_path / "run.npz")
    again = testbed.ProbeLog.load(tmp_path / "run.npz")
    assert again.meta["loop"]["calibration_rate_hz"] == 62.5
    np.testing.assert_array_equal(log_force_xy(again), log_force_xy(b))
