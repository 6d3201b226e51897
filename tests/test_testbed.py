"""The granular test bed: API, bad input, determinism, file format (fast)."""

from __future__ import annotations

import dataclasses
import math
import os
import signal
import time

import numpy as np
import pytest

testbed = pytest.importorskip(
    "grains.testbed", reason="extension built without the 'testbed' feature", exc_type=ImportError
)

import grains  # noqa: E402
from conftest import line_labelled  # noqa: E402
from grains import InvalidInputError  # noqa: E402
from grains.testbed import (  # noqa: E402
    MATERIALS,
    BuriedBox,
    BuriedCylinder,
    BuriedSphere,
    GranularBed,
    ProbeLog,
)

SMALL = {"size_m": (0.08, 0.06, 0.05), "fill_height_m": 0.035}


# Settled beds are cached in a folder of this module's own (see conftest.py).
pytestmark = pytest.mark.usefixtures("isolated_bed_cache")


class _Never:
    """A stand-in detector: never alarms (duck-typed push)."""

    def __init__(self):
        self.n = 0

    def push(self, t_s, fx, fy):
        self.n += 1

        class D:
            state = "clear"

        return D()


class _AlarmAt:
    def __init__(self, k):
        self.k, self.n = k, 0

    def push(self, t_s, fx, fy):
        self.n += 1

        class D:
            state = "proximity" if self.n > self.k else "clear"

        return D()


def test_materials_presets():
    assert list(MATERIALS) == ["sand", "cat_litter", "cassia_seed", "soybean"]
    assert MATERIALS["sand"].coarse_grain_factor == 4.5
    assert MATERIALS["soybean"].coarse_grain_factor == 1.0
    # Angular sand and cat litter, elongated cassia seeds, near-spherical soybeans.
    assert [MATERIALS[m].shape for m in MATERIALS] == ["angular", "angular", "clump", "clump"]
    assert MATERIALS["cassia_seed"].clump_aspect > MATERIALS["soybean"].clump_aspect > 1.0
    assert MATERIALS["soybean"].clump_aspect <= 1.3
    # Size spread: no monodisperse bed (a crystal), at least 12 % for the round soybeans.
    assert all(MATERIALS[m].diameter_spread >= 0.10 for m in MATERIALS)
    assert MATERIALS["soybean"].diameter_spread >= 0.12
    # Rough clay is the roughest grain.
    assert MATERIALS["cat_litter"].friction >= MATERIALS["sand"].friction >= MATERIALS["cassia_seed"].friction


def test_a_core_or_rolling_friction_is_part_of_the_bed_and_none_leaves_the_cache_name_as_it_was():
    sand = MATERIALS["sand"]
    key = GranularBed(material=sand)._key()
    # A material without a core or rolling friction names its settled bed as it did before the
    # fields existed.
    assert "core" not in dataclasses.replace(sand, core=None)._spec()
    assert "rolling_friction" not in sand._spec()
    rolling = dataclasses.replace(sand, rolling_friction=0.2)
    assert rolling._spec()["rolling_friction"] == 0.2 and GranularBed(material=rolling)._key() != key
    assert GranularBed(material=dataclasses.replace(sand, core=None))._key() == key
    assert GranularBed(material=dataclasses.replace(sand, core=0.0))._key() == key
    # The rolling spring's settings name a bed of their own; left at None, they change nothing.
    spring = dataclasses.replace(rolling, rolling_stiffness=0.5, rolling_damping=0.0)
    assert spring._spec()["rolling_stiffness"] == 0.5 and spring._spec()["rolling_damping"] == 0.0
    assert "rolling_stiffness" not in rolling._spec() and "rolling_damping" not in rolling._spec()
    assert GranularBed(material=spring)._key() != GranularBed(material=rolling)._key()
    cored = dataclasses.replace(sand, roundness=0.4, core=0.3)
    assert cored._spec()["core"] == 0.3
    assert GranularBed(material=cored)._key() != GranularBed(material=dataclasses.replace(sand, roundness=0.4))._key()


@pytest.mark.slow  # two small columns settled and slumped: about a minute each
def test_rolling_friction_lets_a_slumped_column_rest_and_run_out_less_far():
    # A 6 x 5 cm column of 3 cm of sand released onto a 6 cm run-out. With rolling friction the
    # grains must come to rest before the step limit (a plain velocity lock left piles creeping)
    # and run out less far: about 6.9 cm without and 6.5 cm with (the front: the 95th
    # percentile of x, so that one grain bouncing ahead does not count).
    def run_out(mu_r: float) -> float:
        m = dataclasses.replace(MATERIALS["sand"], rolling_friction=mu_r)
        bed = GranularBed(material=m, size_m=(0.06, 0.05, 0.05), fill_height_m=0.03, seed=2)
        s = bed.slump_report(0.06, 6000)  # 6 s of 1 ms steps
        assert s.rested and s.steps < 6000 and s.final_speed_m_s < 0.002, (mu_r, s.steps, s.final_speed_m_s)
        return float(np.percentile(s.positions[:, 0], 95))

    free, held = run_out(0.0), run_out(0.3)
    assert held < free - 0.003, (free, held)


def test_the_progress_of_a_probe_in_a_log_is_a_plain_line_a_minute_and_one_at_the_end(capsys):
    from grains.testbed._bed import _Progress

    # stderr is captured, no terminal: a line at 61 s, none at 30 or 90 s, the last always
    clock = iter([0.0, 30.0, 61.0, 90.0, 125.0])
    bar = _Progress(1000, True, "grains.testbed sand", clock=lambda: next(clock))
    for k in (100, 200, 300, 1000):
        bar.update(k)
    bar.close()
    # a run stopped early (an alarm) says where it stopped when it closes
    clock = iter([0.0, 30.0, 40.0])
    bar = _Progress(1000, True, "grains.testbed sand", clock=lambda: next(clock))
    bar.update(100)
    bar.close()
    err = capsys.readouterr().err
    assert err.splitlines() == [
        "grains.testbed sand: 200/1000 samples (20 %), 61 s elapsed, ETA 244 s",
        "grains.testbed sand: 1000/1000 samples (100 %), 125 s elapsed, ETA 0 s",
        "grains.testbed sand: 100/1000 samples (10 %), 40 s elapsed, ETA 360 s",
    ]
    assert "\r" not in err
    # disabled: nothing at all
    quiet = _Progress(10, False, "x", clock=lambda: 0.0)
    quiet.update(10)
    quiet.close()
    assert capsys.readouterr().err == ""


def test_a_slump_refuses_a_bad_step_limit_before_it_settles():
    bed = GranularBed(material="sand", size_m=(0.06, 0.05, 0.05), fill_height_m=0.03, seed=2, cache=False)
    for bad in (0, -1, 1_000_001, 2.5, True, "10"):
        with pytest.raises(InvalidInputError, match="max_steps"):
            bed.slump_report(0.06, bad)
    assert bed._settled is None  # refused before settling


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"material": "gravel"}, "unknown material"),
        ({"objects": [BuriedCylinder(center_xy_m=(0.29, 0.07), radius_m=0.02, top_depth_m=0.01)]}, "outside the bed"),
        ({"objects": [BuriedSphere(center_xy_m=(0.1, 0.07), radius_m=0.04, top_depth_m=0.01)]}, "below the floor"),
        (
            {"objects": [BuriedBox(center_xy_m=(0.1, 0.07), size_m=(0.02, 0.02, 0.02), top_depth_m=-0.01)]},
            "above the surface",
        ),
        ({"size_m": (0.3, 0.14, 0.05), "fill_height_m": 0.065}, "wall height"),
        ({"size_m": (0.3, float("nan"), 0.09)}, "finite"),
        ({"seed": -1}, "seed"),
        ({"objects": ["cylinder"]}, "objects\\[0\\]"),
        ({"material": dataclasses.replace(MATERIALS["sand"], roundness=0.4, core=0.1)}, "core"),
        ({"material": dataclasses.replace(MATERIALS["sand"], core=float("nan"))}, "core"),
        ({"material": dataclasses.replace(MATERIALS["sand"], rolling_friction=-0.1)}, "rolling_friction"),
        ({"material": dataclasses.replace(MATERIALS["sand"], rolling_friction=float("inf"))}, "rolling_friction"),
        ({"material": dataclasses.replace(MATERIALS["sand"], rolling_damping=0.5)}, "set rolling_friction > 0"),
        (
            {"material": dataclasses.replace(MATERIALS["sand"], rolling_friction=0.3, rolling_stiffness=2.0)},
            "rolling_stiffness must be in \\(0, 1\\]",
        ),
        (
            {"material": dataclasses.replace(MATERIALS["sand"], rolling_friction=0.3, rolling_damping=-1.0)},
            "rolling_damping must be in \\[0, 2\\]",
        ),
    ],
)
def test_bad_bed_is_value_error(kwargs, match):
    with pytest.raises(ValueError, match=match) as e:
        GranularBed(**kwargs)
    assert isinstance(e.value, InvalidInputError)


@pytest.mark.parametrize("field", ["rolling_friction", "friction", "core", "rolling_damping"])
def test_a_bool_for_a_material_number_is_refused(field):
    # True would otherwise pass as 1.0 (a bool is an int in Python).
    with pytest.raises(InvalidInputError, match=field):
        dataclasses.replace(MATERIALS["sand"], **{field: True})


def test_bad_run_is_value_error():
    bed = GranularBed(**SMALL)
    path = np.array([[0.02, 0.03], [0.021, 0.03]])
    with pytest.raises(InvalidInputError, match="deep"):
        bed.run_probe(path, depth_m=0.05)  # deeper than the 3.5 cm bed
    with pytest.raises(InvalidInputError, match="deep"):
        bed.run_probe(path, depth_m=0.033)  # the tip would sit on the floor
    with pytest.raises(InvalidInputError, match=r"path_xy\[1\].*not finite"):
        bed.run_probe(np.array([[0.02, 0.03], [np.nan, 0.03]]), depth_m=0.02)
    with pytest.raises(InvalidInputError, match="outside the bed"):
        bed.run_probe(np.array([[0.02, 0.03], [0.09, 0.03]]), depth_m=0.02)
    with pytest.raises(InvalidInputError, match=r"\(N, 2\)"):
        bed.run_probe(np.zeros((3, 3)), depth_m=0.02)
    with pytest.raises(InvalidInputError, match="push"):
        bed.run_probe(path, depth_m=0.02, detector=object())
    with pytest.raises(InvalidInputError, match="noise"):
        bed.run_probe(path, depth_m=0.02, noise_std_n=-1.0)


def _stream(seed, cache=True, **kw):
    bed = GranularBed(seed=seed, cache=cache, **SMALL)
    x = np.linspace(0.02, 0.035, 25)
    path = np.c_[x, np.full_like(x, 0.03)]
    return bed, bed.run_probe(path, depth_m=0.02, progress=False, **kw)


def test_same_seed_same_stream_bit_for_bit_and_seeds_differ():
    # A packing settled here, and the same seed's settled in another process (stored with the
    # test beds, ``./dev test-beds``): the same grains and the same stream to the bit.
    bed_a, a = _stream(0, cache=False)
    bed_b, b = _stream(0)
    for x, y in zip(bed_a.grains_(), bed_b.grains_(), strict=True):
        np.testing.assert_array_equal(x, y)
    np.testing.assert_array_equal(a.force_xy_n, b.force_xy_n)
    np.testing.assert_array_equal(a.force_z_n, b.force_z_n)
    assert np.abs(a.force_xy_n).sum() > 0  # the grains do push on the probe
    _, c = _stream(1)
    assert not np.array_equal(a.force_xy_n, c.force_xy_n)


def test_cached_bed_gives_the_same_stream(tmp_path, monkeypatch):
    monkeypatch.setenv("GRAINS_CACHE_DIR", str(tmp_path))
    x = np.linspace(0.02, 0.03, 12)
    path = np.c_[x, np.full_like(x, 0.03)]
    fresh = GranularBed(seed=5, **SMALL).run_probe(path, depth_m=0.02, progress=False)
    testbed._bed._MEMORY_CACHE.clear()
    assert list((tmp_path / "testbed").glob("bed-*.npz"))
    from_disk = GranularBed(seed=5, **SMALL).run_probe(path, depth_m=0.02, progress=False)
    np.testing.assert_array_equal(fresh.force_xy_n, from_disk.force_xy_n)


def test_noise_and_offset():
    bed = GranularBed(**SMALL)
    n = 60
    x = np.linspace(0.02, 0.03, n)
    path = np.c_[x, np.full_like(x, 0.03)]
    clean = bed.run_probe(path, depth_m=0.02, progress=False)
    sigma = 0.1
    noisy = bed.run_probe(
        path, depth_m=0.02, noise_std_n=sigma, zero_offset_n=(1.0, -2.0), noise_seed=3, progress=False
    )
    diff = noisy.force_xy_n - clean.force_xy_n - np.array([1.0, -2.0])
    # The difference is the sensor noise alone: N(0, σ²) on fx and fy, n = 60 samples each.
    # Its mean per axis is within 5 standard errors (5σ/√n = 0.065 N) of 0: the offset is exact.
    assert np.all(np.abs(diff.mean(axis=0)) < 5 * sigma / np.sqrt(n))
    # Its std (pooled over both axes, each about its own mean: 2n − 2 = 118 degrees of freedom)
    # lies in the two-sided 1 − 10⁻⁶ chi-square interval, σ·√(χ²₁₁₈(p)/118) for p = 5·10⁻⁷ and
    # 1 − 5·10⁻⁷: 0.698σ … 1.331σ (measured: 0.1004 N).
    resid = diff - diff.mean(axis=0)
    s = np.sqrt((resid**2).sum() / (2 * n - 2))
    assert 0.698 * sigma < s < 1.331 * sigma
    np.testing.assert_array_equal(noisy.force_z_n, clean.force_z_n)


def test_run_log_fields_stop_and_save_load(tmp_path):
    cyl = BuriedCylinder(center_xy_m=(0.06, 0.03), radius_m=0.008, top_depth_m=0.005)
    bed = GranularBed(objects=[cyl], **SMALL)
    x = np.linspace(0.015, 0.045, 40)
    path = np.c_[x, np.full_like(x, 0.03)]
    det = _AlarmAt(10)
    log = bed.run_probe(path, depth_m=0.02, detector=det, progress=False)
    assert log.stop_index == 10 and len(log) == 11 and det.n == 11
    assert log.contact_index is None and not log.collided
    # ζ = plan distance from the probe axis to the cylinder at the stop (eq:sensing_range).
    assert log.sensing_range_m == pytest.approx(cyl.distance_m(tuple(log.xy_m[10])), abs=1e-9)
    np.testing.assert_allclose(log.gap_m, [cyl.distance_m(tuple(p)) - 0.005 for p in log.xy_m], atol=1e-9)
    assert log.t_s[1] == pytest.approx(0.016)
    assert log.xy_m.shape == (11, 2) and log.force_xy_n.shape == (11, 2)
    assert set(log.state) == {"clear", "proximity"}
    # Without stopping: it runs until the probe touches the cylinder, and ends there.
    x = np.linspace(0.015, 0.05, 45)
    full = bed.run_probe(np.c_[x, np.full_like(x, 0.03)], depth_m=0.02, detector=_Never(), progress=False)
    assert full.collided and full.stop_index is None and full.sensing_range_m is None
    k = full.contact_index
    assert k == len(full) - 1 and full.gap_m[k] <= 0 < full.gap_m[k - 1]
    # File format round trip.
    f = tmp_path / "run.npz"
    log.save(f)
    back = ProbeLog.load(f)
    for name in ("t_s", "xy_m", "force_xy_n", "force_z_n", "gap_m", "state", "z", "dynamic_grains"):
        np.testing.assert_array_equal(getattr(back, name), getattr(log, name))
    assert (back.stop_index, back.contact_index, back.collided) == (10, None, False)
    assert back.sensing_range_m == log.sensing_range_m and back.meta == log.meta
    # Another schema is refused.
    np.savez(tmp_path / "other.npz", header=np.array('{"schema": "x", "version": 1}'))
    with pytest.raises(InvalidInputError, match="schema"):
        ProbeLog.load(tmp_path / "other.npz")
    with pytest.raises(InvalidInputError):
        ProbeLog.load(tmp_path / "missing.npz")


def test_plot_top_view_png(tmp_path):
    pytest.importorskip("matplotlib")
    from matplotlib import patches
    from matplotlib.colors import to_rgba

    cyl = BuriedCylinder(center_xy_m=(0.06, 0.03), radius_m=0.008, top_depth_m=0.005)
    bed = GranularBed(objects=[cyl], **SMALL)
    x = np.linspace(0.015, 0.03, 10)
    log = bed.run_probe(np.c_[x, np.full_like(x, 0.03)], depth_m=0.02, detector=_AlarmAt(5), progress=False)
    assert log.stop_index == 5
    out = tmp_path / "top.png"
    from grains.plots import plot_top_view

    drawn = plot_top_view(log, bed=bed, path=out)
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    from_log = plot_top_view(log, path=tmp_path / "from_log.png")  # from the log alone
    assert (tmp_path / "from_log.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    for ax in (drawn, from_log):
        # what the top view shows: the bed's box, the cylinder's footprint, the probe's path
        # sample by sample, and a probe-sized red disc at the stop sample
        box = next(p for p in ax.patches if isinstance(p, patches.Rectangle))
        assert (box.get_x(), box.get_y(), box.get_width(), box.get_height()) == (0, 0, *SMALL["size_m"][:2])
        discs = [p for p in ax.patches if isinstance(p, patches.Circle)]
        assert len(discs) == 2
        footprint, stop = discs
        assert footprint.center == cyl.center_xy_m and footprint.radius == cyl.radius_m
        np.testing.assert_array_equal(stop.center, log.xy_m[5])
        assert stop.radius == testbed.PROBE_RADIUS_M and stop.get_facecolor() == to_rgba("tab:red")
        path = line_labelled(ax, "probe path")
        np.testing.assert_array_equal(np.c_[path.get_xdata(), path.get_ydata()], log.xy_m)
        labels = [t.get_text() for t in ax.get_legend().get_texts()]
        assert f"stop (alarm), ζ = {100 * log.sensing_range_m:.1f} cm" in labels
        assert not any(lab.startswith("contact") for lab in labels)  # it stopped 2.4 cm short


def test_gap_of_shapes_matches_python_geometry():
    objs = [
        BuriedBox(center_xy_m=(0.05, 0.03), size_m=(0.01, 0.02, 0.01), top_depth_m=0.005, yaw_rad=0.3),
        BuriedSphere(center_xy_m=(0.02, 0.045), radius_m=0.008, top_depth_m=0.002),
    ]
    bed = GranularBed(objects=objs, **SMALL)
    path = np.array([[0.02, 0.02], [0.025, 0.02], [0.03, 0.025]])
    log = bed.run_probe(path, depth_m=0.02, progress=False, stop_on_contact=False)
    # The probe spans the sphere's equator: its widest section counts.
    for p, g in zip(log.xy_m, log.gap_m, strict=True):
        want = min(o.distance_m(tuple(p)) for o in objs) - 0.005
        assert g == pytest.approx(want, abs=1e-9)
    assert math.isfinite(log.gap_m[0])


def test_drives_the_real_proximity_detector():
    import grains

    bed = GranularBed(**SMALL)
    x = np.linspace(0.02, 0.04, 80)
    det = grains.ProximityDetector(threshold=50.0, period_samples=40.0, window=40, horizon=20)
    # With a sensor's noise (0.05 N): a noiseless straight drag is so smooth that its loading
    # ramp over the first 0.2 s reads as a step, and the detector rightly refuses to arm on it.
    path = np.c_[x, np.full_like(x, 0.03)]
    log = bed.run_probe(path, depth_m=0.02, detector=det, progress=False, noise_std_n=0.05)
    # It warms up on the first window (40 samples, unscored), then scores every sample; with
    # z̄ = 50 far above the bed's |z| (at most 4.0 here) it never alarms: clear to the end of
    # the path.
    assert list(log.state) == ["warming_up"] * 40 + ["clear"] * 40
    assert np.isnan(log.z[:40]).all() and np.isfinite(log.z[40:]).all()
    assert np.abs(log.z[40:]).max() < 10 and log.stop_index is None and len(log) == 80


def test_bury_digs_an_object_into_a_settled_packing():
    bed = GranularBed(material="sand", seed=4, **SMALL)
    with pytest.raises(grains.NotFittedError, match="settle"):
        bed.grains_()  # settling takes tens of seconds: never as a side effect of a read
    with pytest.raises(grains.NotFittedError):
        _ = bed.n_grains_
    p0, _, _ = bed.settle().grains_()
    cyl = BuriedCylinder(center_xy_m=(0.05, 0.03), radius_m=0.012, top_depth_m=0.008)
    buried = bed.bury(cyl)
    # The old bed is untouched; the new one has the object and fewer grains.
    assert bed.objects == () and bed.n_grains_ == len(p0)
    assert buried.objects == (cyl,) and buried.buried_ == (cyl,)
    assert "buried after settling" in repr(buried)
    p1, _, d1 = buried.grains_()
    assert len(p0) - len(p1) > 20
    # No grain centre inside the cylinder (its footprint, below its top).
    top = bed.fill_height_m - cyl.top_depth_m
    r = np.hypot(p1[:, 0] - 0.05, p1[:, 1] - 0.03)
    assert not ((r < cyl.radius_m) & (p1[:, 2] < top)).any()
    # Far from it the packing is the settled one, grain for grain.
    far = np.hypot(p0[:, 0] - 0.05, p0[:, 1] - 0.03) > cyl.radius_m + 6 * 0.005
    far1 = np.hypot(p1[:, 0] - 0.05, p1[:, 1] - 0.03) > cyl.radius_m + 6 * 0.005
    assert far.sum() > 50
    np.testing.assert_array_equal(np.sort(p0[far], axis=0), np.sort(p1[far1], axis=0))
    # A probe run sees the object: its gap closes to contact.
    log = buried.run_probe([(0.02 + 0.0004 * k, 0.03) for k in range(60)], depth_m=0.02)
    assert log.gap_m[0] == pytest.approx(0.05 - 0.012 - 0.02 - testbed.PROBE_RADIUS_M, abs=1e-6)
    assert log.collided
    # The same burial again is the same bed, bit for bit.
    np.testing.assert_array_equal(bed.bury(cyl).grains_()[0], p1)
    with pytest.raises(InvalidInputError, match="outside the bed"):
        bed.bury(BuriedCylinder(center_xy_m=(0.075, 0.03), radius_m=0.012, top_depth_m=0.008))
    with pytest.raises(InvalidInputError, match="objects\\[0\\]"):
        bed.bury("cylinder")


def test_sham_bury_digs_and_refills_the_same_hole_without_the_object():
    bed = GranularBed(material="sand", seed=4, **SMALL).settle()
    p0, _, _ = bed.grains_()
    cyl = BuriedCylinder(center_xy_m=(0.05, 0.03), radius_m=0.012, top_depth_m=0.008)
    sham = bed.sham_bury(cyl)
    # Every grain is back, there is no object, and the hole holds grains again.
    assert sham.objects == () and sham.sham_buried_ == (cyl,) and sham.n_grains_ == len(p0)
    p1, _, _ = sham.grains_()
    top = bed.fill_height_m - cyl.top_depth_m
    inside = lambda p: ((np.hypot(p[:, 0] - 0.05, p[:, 1] - 0.03) < cyl.radius_m) & (p[:, 2] < top)).sum()  # noqa: E731
    assert inside(p1) > 0.6 * inside(p0)
    assert not np.array_equal(np.sort(p0, axis=0), np.sort(p1, axis=0))  # the hole was dug
    # A probe feels no object in it.
    log = sham.run_probe([(0.02 + 0.0004 * k, 0.03) for k in range(20)], depth_m=0.02, progress=False)
    assert np.isinf(log.gap_m).all() and not log.collided
    with pytest.raises(InvalidInputError, match="objects\\[0\\]"):
        bed.sham_bury("cylinder")


@pytest.mark.skipif(not hasattr(os, "fork"), reason="fork is POSIX")
def test_a_run_started_before_a_fork_steps_in_the_child_as_in_the_parent():
    # The parent's pool threads are not forked: a world built before the fork must move to the
    # child's own pool, not wait for them for ever.
    bed = GranularBed(seed=1, **SMALL)
    run = bed.start_run((0.03, 0.03), depth_m=0.02)
    r, w = os.pipe()
    pid = os.fork()
    if pid == 0:
        code = 1
        try:
            os.write(w, repr(run.advance(0.031, 0.03)).encode())
            code = 0
        finally:
            os._exit(code)
    os.close(w)
    deadline = time.monotonic() + 120
    while (done := os.waitpid(pid, os.WNOHANG))[0] == 0 and time.monotonic() < deadline:
        time.sleep(0.05)
    if done[0] == 0:
        os.kill(pid, signal.SIGKILL)
        os.waitpid(pid, 0)
        pytest.fail("the child hung stepping a world built before the fork")
    assert os.waitstatus_to_exitcode(done[1]) == 0
    with os.fdopen(r) as f:
        child = f.read()
    # The same step in the parent gives the same reading, bit for bit.
    assert child == repr(run.advance(0.031, 0.03))


def test_a_run_tallies_its_rolling_joints():
    # Without rolling friction there are no rolling joints to count.
    run = GranularBed(**SMALL).start_run((0.03, 0.03), depth_m=0.02)
    for k in range(5):
        run.advance(0.03 + 0.0005 * k, 0.03)
    assert run.rolling_tally() == (0, 0, 0)
    # With it, every touching pair of a dynamic grain has one, counted at each step: the count
    # grows with every sample; those slipping or at their cap are some of them (their shares
    # on a ball that rolls or is held are the Rust test's to check).
    sand = dataclasses.replace(MATERIALS["sand"], rolling_friction=0.3)
    bed = GranularBed(material=sand, size_m=(0.06, 0.05, 0.04), fill_height_m=0.02)
    run = bed.start_run((0.02, 0.025), depth_m=0.01)
    tallies = [run.rolling_tally()]
    for k in range(5):
        run.advance(0.02 + 0.0005 * k, 0.025)
        tallies.append(run.rolling_tally())
    steps = [t[0] for t in tallies]
    assert all(b > a for a, b in zip(steps, steps[1:], strict=False)), tallies
    assert all(0 <= slipping <= n and 0 <= at_cap <= n for n, slipping, at_cap in tallies)
    assert tallies[-1][1] > 0 and tallies[-1][2] > 0  # a probe pushing in makes some pairs roll
