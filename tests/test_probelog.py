"""The run log without the test bed: its two rules (ζ, collision), its file format, and the
version-1 files written before the (N, 2) force was named ``force_xy_n``."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

import grains
from grains.probelog import SCHEMA, ProbeLog, is_collision, sensing_range_m


def _log(n=6, stop=3, contact=None, gap=None):
    rng = np.random.default_rng(0)
    return ProbeLog(
        t_s=np.arange(n) / 62.5,
        xy_m=rng.uniform(size=(n, 2)),
        force_xy_n=rng.normal(size=(n, 2)),
        force_z_n=rng.normal(size=n),
        gap_m=np.linspace(0.05, 0.0, n) if gap is None else gap,
        state=np.array(["clear"] * n),
        z=rng.normal(size=n),
        dynamic_grains=np.arange(n, dtype=np.int64),
        contact_index=contact,
        stop_index=stop,
        probe_radius_m=0.005,
        meta={"material": {"name": "sand"}, "probe_radius_m": 0.005},
    )


def test_sensing_range_is_gap_plus_probe_radius():
    assert sensing_range_m(0.031, 0.005) == pytest.approx(0.036, rel=1e-15)
    assert sensing_range_m(math.inf, 0.005) is None
    log = _log(stop=2)
    assert log.sensing_range_m == pytest.approx(log.gap_m[2] + 0.005, rel=1e-15)
    assert _log(stop=None).sensing_range_m is None
    assert _log(stop=2, gap=np.full(6, np.inf)).sensing_range_m is None


@pytest.mark.parametrize(
    ("contact", "stop", "collided"),
    [(None, None, False), (None, 3, False), (5, None, True), (5, 3, False), (3, 3, True), (2, 3, True)],
)
def test_one_rule_for_a_collision(contact, stop, collided):
    assert is_collision(contact, stop) is collided
    assert _log(stop=stop, contact=contact).collided is collided


def test_magnitude_is_eq_force_pattern():
    log = _log()
    np.testing.assert_array_equal(log.force_magnitude_n, np.hypot(log.force_xy_n[:, 0], log.force_xy_n[:, 1]))


def test_round_trip_and_version_1_files_still_load(tmp_path):
    log = _log(stop=2, contact=5)
    log.save(tmp_path / "v2.npz")
    back = ProbeLog.load(tmp_path / "v2.npz")
    np.testing.assert_array_equal(back.force_xy_n, log.force_xy_n)
    assert (back.stop_index, back.contact_index, back.collided, back.probe_radius_m) == (2, 5, False, 0.005)
    with np.load(tmp_path / "v2.npz") as z:
        assert "force_xy_n" in z.files and "force_n" not in z.files
        assert json.loads(str(z["header"][()]))["version"] == 2
    # A version-1 file: the (N, 2) force under "force_n", ζ and the flag in the header.
    header = {
        "schema": SCHEMA,
        "version": 1,
        "contact_index": 5,
        "stop_index": 2,
        "sensing_range_m": float(log.gap_m[2] + 0.005),
        "collided": False,
        "meta": log.meta,
    }
    np.savez_compressed(
        tmp_path / "v1.npz",
        header=np.array(json.dumps(header)),
        t_s=log.t_s,
        xy_m=log.xy_m,
        force_n=log.force_xy_n,
        force_z_n=log.force_z_n,
        gap_m=log.gap_m,
        state=log.state,
        z=log.z,
        dynamic_grains=log.dynamic_grains,
    )
    old = ProbeLog.load(tmp_path / "v1.npz")
    np.testing.assert_array_equal(old.force_xy_n, log.force_xy_n)
    assert old.sensing_range_m == header["sensing_range_m"] and old.collided is False
    header["version"] = 3
    np.savez(tmp_path / "v3.npz", header=np.array(json.dumps(header)))
    with pytest.raises(grains.InvalidInputError, match="version 3"):
        ProbeLog.load(tmp_path / "v3.npz")
