"""Autonomous calibration D = {MV*, T*, z̄}: the sweep, the file format, bad files."""

from __future__ import annotations

import dataclasses
import json
import math
import warnings

import numpy as np
import pytest

import grains
from grains import Calibration, CalibrationError, GrainsError, InvalidInputError, calibrate
from grains.calibration import SCHEMA, SCHEMA_VERSION, _checksum, _to_toml, score_stream


def _stream(n: int, period: float, noise: float, seed: int, bursts: int = 0) -> np.ndarray:
    """A rotating periodic force (fx, fy) whose magnitude repeats every ``period`` samples, with
    white noise and optionally a few short bursts (a stream the GP explains badly)."""
    rng = np.random.default_rng(seed)
    k = np.arange(n)
    ph = 2 * np.pi * k / period
    mag = 1.5 + 0.4 * np.sin(ph) + 0.15 * np.cos(2 * ph + 0.3) + noise * rng.standard_normal(n)
    for j in rng.choice(np.arange(n // 3, n - 20), size=bursts, replace=False):
        mag[j : j + 5] += 1.0
    return np.column_stack([mag * np.cos(ph), mag * np.sin(ph)])


def _traj(mv: float) -> grains.SpiralTrajectory:
    return grains.SpiralTrajectory(circle_radius_m=0.02, advance_m=0.01, speed_fraction=mv)


def _recorded(mvs, loops=6, bursty=()):
    out = {}
    for i, mv in enumerate(mvs):
        T = _traj(mv).period_samples
        out[mv] = _stream(int(loops * T), T, 0.05, seed=i, bursts=6 if mv in bursty else 0)
    return out


def test_score_stream_on_a_clean_periodic_stream():
    T = _traj(0.5).period_samples
    n = int(6 * T)
    row = score_stream(_stream(n, T, 0.05, 1), period_samples=T, pattern_loops=2)
    assert row.pattern_samples == round(2 * T)
    # fit pattern k, score k+1: everything after the first pattern is scored (the last
    # pattern of six loops' stream is one sample short)
    assert row.n_scored == n - row.pattern_samples and row.n_samples == n
    # The GP explains a clean periodic stream down to its noise: the z-scores of the 701 scored
    # samples are about standard normal. Their RMS is 1 within 0.15 (≈ 5 standard errors,
    # 1/√(2n) = 0.027; measured 1.073), and their largest is that of ~700 normal draws, 2.5 to
    # 5 (measured 3.75).
    assert abs(row.rmse - 1.0) < 0.15
    assert 2.5 < row.max_z < 5.0
    assert math.isclose(row.hyperparameters["periodicity"], T, rel_tol=0.1)


def test_score_stream_bad_input():
    T = 175.4
    with pytest.raises(InvalidInputError, match="fewer than two patterns"):
        score_stream(np.ones((300, 2)), period_samples=T, pattern_loops=1)
    with pytest.raises(InvalidInputError, match="NaN"):
        score_stream(np.full((1000, 2), np.nan), period_samples=T)
    with pytest.raises(InvalidInputError, match="shape"):
        score_stream(np.ones((1000, 3)), period_samples=T)
    with pytest.raises(InvalidInputError, match="pattern_loops"):
        score_stream(np.ones((1000, 2)), period_samples=T, pattern_loops=0)


def test_sweep_picks_the_smallest_rmse_and_its_max_z():
    mvs = (0.4, 0.5, 0.7)
    rep = calibrate(
        _recorded(mvs, bursty=(0.4, 0.7)),
        speed_fractions=mvs,
        material="generated",
        progress=False,
        threshold_rule="paper_max",
    )
    rmse = {r.speed_fraction: r.rmse for r in rep.rows}
    assert min(rmse, key=rmse.get) == 0.5
    cal = rep.calibration
    best = next(r for r in rep.rows if r.best)
    assert [r.best for r in rep.rows].count(True) == 1
    assert cal.speed_fraction == 0.5 == best.speed_fraction
    assert cal.threshold == best.max_z
    assert math.isclose(cal.period_samples, _traj(0.5).period_samples)
    assert cal.window == best.pattern_samples and cal.horizon == cal.window // 2
    assert cal.material == "generated" and cal.source == "recorded streams"
    assert set(cal.kernel) == {"variance", "length_scale", "periodicity", "noise_level"}
    text = rep.table()
    assert "0.50" in text and "*" in text and "z̄" in text


def test_callable_source_gets_the_planned_spiral(tmp_path):
    seen = []

    def robot(path_xy):
        seen.append(np.asarray(path_xy).copy())
        # the force turns with the probe around its circle: magnitude periodic with the loop
        n = len(path_xy)
        T = _traj(0.7).period_samples if len(seen) == 2 else _traj(0.6).period_samples
        return _stream(n, T, 0.05, seed=len(seen))

    rep = calibrate(robot, speed_fractions=(0.6, 0.7), advance_total_m=0.06, progress=False, threshold_rule="paper_max")
    assert len(seen) == 2
    for path, mv in zip(seen, (0.6, 0.7), strict=True):
        # 6 loops of the spiral at MV: 6 periods of samples (the end may round by a sample)
        assert abs(len(path) - 6 * _traj(mv).period_samples) <= 2
        # it starts on its first circle: the footprint is about advance + 2 CR long
        assert 0.06 + 0.03 < path[:, 0].max() - path[:, 0].min() < 0.06 + 0.04 + 1e-6
    csv_path = rep.to_csv(tmp_path / "sweep.csv")
    lines = csv_path.read_text().splitlines()
    assert lines[0].startswith("speed_fraction,period_samples,pattern_samples,rmse,max_z")
    assert len(lines) == 3


def test_bad_sources_and_options():
    with pytest.raises(InvalidInputError, match="no recorded stream"):
        calibrate({0.2: np.ones((10, 2))}, speed_fractions=(0.2, 0.3))
    with pytest.raises(InvalidInputError, match="speed fraction"):
        calibrate({}, speed_fractions=(0.2, 1.5))
    with pytest.raises(InvalidInputError, match="duplicates"):
        calibrate({}, speed_fractions=(0.2, 0.2))
    with pytest.raises(InvalidInputError, match="source must be"):
        calibrate(42, speed_fractions=(0.2,))
    with pytest.raises(InvalidInputError, match="returned shape"):
        calibrate(lambda p: np.ones(3), speed_fractions=(0.7,), advance_total_m=0.03, threshold_rule="paper_max")
    with pytest.raises(InvalidInputError, match="pattern_loops"):
        calibrate({}, speed_fractions=(0.2,), pattern_loops=-1)
    with pytest.raises(InvalidInputError, match="at least 2"):  # before any probing
        calibrate(lambda p: 1 / 0, speed_fractions=(0.7,), pattern_loops=1.5)


# -- the file ---------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def cal() -> Calibration:
    mvs = (0.5, 0.7)
    return calibrate(
        _recorded(mvs), speed_fractions=mvs, material="sand", progress=False, threshold_rule="paper_max"
    ).calibration


def test_round_trip(tmp_path, cal):
    p = cal.save(tmp_path / "sand.toml")
    back = Calibration.load(p)
    assert back == cal
    text = p.read_text()
    assert f'schema = "{SCHEMA}"' in text and "checksum = " in text and "[kernel]" in text
    # what the detector is built from
    det = back.detector()
    assert det.threshold == cal.threshold and det.window == cal.window and det.horizon == cal.horizon
    traj = back.trajectory()
    assert traj.speed_fraction == cal.speed_fraction
    assert math.isclose(traj.period_samples, cal.period_samples)
    Calibration.load(p, trajectory=traj, sample_rate_hz=62.5, material="sand")


def test_mismatched_trajectory_rate_or_material_is_an_error(tmp_path, cal):
    p = cal.save(tmp_path / "c.toml")
    other = grains.SpiralTrajectory(circle_radius_m=0.03, advance_m=0.01, speed_fraction=cal.speed_fraction)
    with pytest.raises(CalibrationError, match="circle_radius_m"):
        Calibration.load(p, trajectory=other)
    with pytest.raises(CalibrationError, match="sample rate"):
        Calibration.load(p, sample_rate_hz=100.0)
    with pytest.raises(CalibrationError, match="material"):
        Calibration.load(p, material="soybean")
    slow = grains.SpiralTrajectory(circle_radius_m=0.02, advance_m=0.01, speed_fraction=0.2)
    with pytest.raises(CalibrationError, match="speed_fraction"):
        cal.check_compatible(slow)


def _rewrite(cal: Calibration, mutate) -> str:
    content = cal._content()
    mutate(content)
    return _to_toml(content, _checksum(content))


@pytest.mark.parametrize(
    ("text_of", "match"),
    [
        (lambda c: "schema = [unclosed", "not a valid TOML"),
        (lambda c: c.to_toml().replace(f'"{SCHEMA}"', '"someone.else"'), "not a GRAINS calibration"),
        (
            lambda c: c.to_toml().replace(f"schema_version = {SCHEMA_VERSION}", "schema_version = 99"),
            "schema version 99",
        ),
        (lambda c: c.to_toml().replace("threshold = ", "threshold = 1"), "checksum mismatch"),
        (lambda c: "\n".join(ln for ln in c.to_toml().splitlines() if not ln.startswith("checksum")), "checksum"),
        (lambda c: _rewrite(c, lambda d: d["calibration"].pop("threshold")), "missing calibration.threshold"),
        (lambda c: _rewrite(c, lambda d: d["detector"].update(window="big")), "wrong type"),
        (lambda c: _rewrite(c, lambda d: d["calibration"].update(speed_fraction=1.5)), "not in"),
        (lambda c: _rewrite(c, lambda d: d["detector"].update(horizon=10**6)), "horizon"),
        (lambda c: _rewrite(c, lambda d: d["sweep"][0].pop("rmse")), "sweep row"),
    ],
)
def test_bad_files_are_rejected(tmp_path, cal, text_of, match):
    p = tmp_path / "bad.toml"
    p.write_text(text_of(cal))
    with pytest.raises(CalibrationError, match=match) as info:
        Calibration.load(p)
    assert isinstance(info.value, GrainsError) and isinstance(info.value, ValueError)


def test_unreadable_files_are_rejected(tmp_path):
    with pytest.raises(CalibrationError, match="cannot read"):
        Calibration.load(tmp_path / "missing.toml")
    p = tmp_path / "binary.toml"
    p.write_bytes(b"\xff\xfe\x00garbage")
    with pytest.raises(CalibrationError):
        Calibration.load(p)


def test_non_finite_values_are_not_written(cal, tmp_path):
    import dataclasses

    bad = dataclasses.replace(cal, threshold=float("inf"))
    with pytest.raises(InvalidInputError):
        bad.save(tmp_path / "x.toml")
    assert not (tmp_path / "x.toml").exists()


def test_checksum_covers_the_sweep(tmp_path, cal):
    text = cal.to_toml()
    row_rmse = f"rmse = {cal.sweep[0].rmse!r}"
    assert row_rmse in text
    p = tmp_path / "s.toml"
    p.write_text(text.replace(row_rmse, "rmse = 0.0", 1))
    with pytest.raises(CalibrationError, match="checksum"):
        Calibration.load(p)


# -- shipped calibrations ----------------------------------------------------------------------


def test_shipped_calibrations_load_for_every_preset():
    from grains.testbed import MATERIALS

    assert Calibration.shipped_materials() == sorted(MATERIALS)
    for name in MATERIALS:
        c = Calibration.for_material(name)
        assert c.material == name
        # the sweep covers MV 0.2 … 0.7, and MV* is its row of least RMSE (marked best)
        assert [r.speed_fraction for r in c.sweep] == [0.2, 0.3, 0.4, 0.5, 0.6, 0.7]
        best = min(c.sweep, key=lambda r: r.rmse)
        assert [r.best for r in c.sweep] == [r is best for r in c.sweep]
        assert c.speed_fraction == best.speed_fraction and c.period_samples == best.period_samples
        assert c.threshold > 2.0
        assert c.source.startswith(f"testbed {name}")
        c.check_compatible(c.trajectory(), sample_rate_hz=62.5, material=name)


#: Shipped calibrations still made on an earlier test-bed model, to be made again on this one
#: (``grains calibrate --material NAME --jobs 2``; soybean's took 64 minutes of two cores on
#: model 6).
_NOT_YET_REMADE = {"sand", "cat_litter", "cassia_seed"}


@pytest.mark.parametrize(
    "name",
    [
        pytest.param(n, marks=pytest.mark.xfail(strict=True, reason="made on an earlier bed model"))
        if n in _NOT_YET_REMADE
        else n
        for n in ("sand", "cat_litter", "cassia_seed", "soybean")
    ],
)
def test_shipped_calibration_was_made_on_this_bed_model(name):
    from grains.testbed import BED_MODEL

    with warnings.catch_warnings():
        warnings.simplefilter("error", grains.CalibrationWarning)
        c = Calibration.for_material(name)
    assert c.source == f"testbed {name} seed 0, bed model {BED_MODEL}"


def test_a_shipped_calibration_of_another_bed_model_warns(tmp_path, monkeypatch, cal):
    from grains import calibration as module
    from grains.testbed import BED_MODEL

    monkeypatch.setattr(module, "_SHIPPED", tmp_path)
    for source, warns in (
        (f"testbed sand seed 0, bed model {BED_MODEL - 1}", True),
        ("testbed sand seed 0", True),  # made before the model was recorded
        (f"testbed sand seed 0, bed model {BED_MODEL}", False),
        ("recorded streams", False),  # a real rig's: no bed model to compare
    ):
        dataclasses.replace(cal, source=source).save(tmp_path / "sand.toml")
        with warnings.catch_warnings(record=True) as seen:
            warnings.simplefilter("always")
            Calibration.for_material("sand")
        got = [w for w in seen if issubclass(w.category, grains.CalibrationWarning)]
        assert bool(got) == warns, source
        if warns:
            assert "grains calibrate --material sand" in str(got[0].message)
        # a folder the caller names is the caller's: no warning
        with warnings.catch_warnings():
            warnings.simplefilter("error", grains.CalibrationWarning)
            Calibration.for_material("sand", folder=tmp_path)


def test_unknown_or_unshipped_material_is_a_clear_error():
    with pytest.raises(CalibrationError, match="no shipped calibration for material 'gravel'; shipped: cassia_seed"):
        Calibration.for_material("gravel")


def test_summary_is_json_serialisable(cal):
    # The study's summary.json stores each calibration as this content: it must come back from
    # JSON unchanged (plain types only: no tuples, no NaN) and still be the whole calibration.
    content = cal._content()
    back = json.loads(json.dumps(content, allow_nan=False))
    assert back == content
    assert Calibration.from_toml(_to_toml(back, _checksum(back))) == cal


def test_operating_point_is_the_smallest_rmse_and_z_bar_its_max_z():
    from grains.calibration import SweepRow, operating_point

    rows = [
        SweepRow(mv, 100.0, 200, rmse, mz, 10, 400, {})
        for mv, rmse, mz in ((0.2, 1.3, 5.0), (0.3, 0.9, 3.1), (0.4, 1.1, 2.0))
    ]
    assert operating_point(rows) == 1
    rep = calibrate(
        _recorded((0.3, 0.5)), speed_fractions=(0.3, 0.5), material="x", progress=False, threshold_rule="paper_max"
    )
    k = operating_point(rep.rows)
    assert rep.rows[k].best and rep.calibration.speed_fraction == rep.rows[k].speed_fraction
    assert rep.calibration.threshold == rep.rows[k].max_z
    with pytest.raises(InvalidInputError):
        operating_point([])


def test_a_material_name_is_not_a_source():
    with pytest.raises(InvalidInputError, match="GranularBed"):
        calibrate("sand", speed_fractions=(0.2,))


def test_detector_takes_the_fitted_kernel_as_its_gp_template(cal):
    gp = cal.gp()
    assert gp is not None and gp.periodicity is None
    assert (gp.variance, gp.length_scale, gp.noise_level) == tuple(
        cal.kernel[k] for k in ("variance", "length_scale", "noise_level")
    )
    det = cal.detector()
    assert (det.period_samples, det.window, det.horizon, det.threshold) == (
        cal.period_samples,
        cal.window,
        cal.horizon,
        cal.threshold,
    )
    # the start-up ramp is kept out of the first window: a tenth of T*
    assert det.lead_in == cal.lead_in == math.ceil(cal.period_samples / 10)
    assert cal.detector(lead_in=0).lead_in == 0


# -- on the test bed ---------------------------------------------------------------------------


def _planned(bed, advance_m, circle_radius_m=0.02):
    x0 = 0.5 * (bed.size_m[0] - advance_m - 2 * circle_radius_m)
    return (x0, 0.5 * bed.size_m[1]), (x0 + advance_m, 0.5 * bed.size_m[1])


@pytest.mark.usefixtures("isolated_bed_cache")
def test_short_testbed_calibration_yields_a_table_and_a_valid_file(tmp_path):
    testbed = pytest.importorskip("grains.testbed", exc_type=ImportError)
    bed = testbed.GranularBed(material="sand", size_m=(0.13, 0.09, 0.07), fill_height_m=0.045, seed=3)
    # six loops of a small spiral (CR 1 cm, AV 0.5 cm): three two-loop patterns in 3 cm of
    # advance, as many samples as three loops of the default spiral
    small = {"circle_radius_m": 0.01, "advance_m": 0.005}
    kw = {
        "speed_fractions": (0.6, 0.7),
        "advance_total_m": 0.03,
        "pattern_loops": 2,
        "depth_m": 0.015,  # 1.5 cm (2.5 grains): 75 s here instead of 114 s at 2 cm
        "threshold_rule": "paper_max",
        **small,
    }
    # two worker processes, each spiral kept in the work folder as it finishes
    rep = calibrate(bed, progress=False, jobs=2, work_dir=tmp_path / "parts", **kw)
    assert sorted(f.name for f in (tmp_path / "parts").glob("*.npz")) == ["mv-0.6.npz", "mv-0.7.npz"]
    assert [r.speed_fraction for r in rep.rows] == [0.6, 0.7]
    for r in rep.rows:
        assert r.n_scored >= 2 * r.pattern_samples and np.isfinite(r.rmse) and r.max_z > 0
    cal = rep.calibration
    assert cal.material == "sand" and cal.source == f"testbed sand seed 3, bed model {testbed.BED_MODEL}"
    # the force streams are the bed's, one per speed, six loops each (two patterns would do,
    # but one scored pattern gives a z̄ far above what a file may hold)
    for mv, f in rep.streams.items():
        traj = grains.SpiralTrajectory(speed_fraction=mv, **small)
        assert abs(len(f) - 6 * traj.period_samples) <= 2 and np.abs(f).max() > 0.05
    back = Calibration.load(cal.save(tmp_path / "sand.toml"), material="sand")
    assert back == cal

    # a worker's stream is the one the bed gives in this process (the physics is causal: the
    # first 60 samples of a run are those of a run along the path's first 60 points)
    traj = grains.SpiralTrajectory(speed_fraction=0.7, **small)
    path = np.asarray(traj.sample_positions(*_planned(bed, 0.03, circle_radius_m=0.01)))[:60]
    assert np.array_equal(rep.streams[0.7][:60], bed.run_probe(path, depth_m=0.015, progress=False).force_xy_n)

    # run again with the folder: resumed from it, nothing probed
    class NoProbing(testbed.GranularBed):
        def run_probe(self, *a, **k):
            raise AssertionError("probed again")

    again = NoProbing(material="sand", size_m=(0.13, 0.09, 0.07), fill_height_m=0.045, seed=3)
    resumed = calibrate(again, progress=False, jobs=2, work_dir=tmp_path / "parts", **kw)
    assert resumed.rows == rep.rows
    # another depth is another stream: not taken from the folder
    with pytest.raises(AssertionError, match="probed again"):
        calibrate(again, progress=False, work_dir=tmp_path / "parts", **{**kw, "depth_m": 0.02})
    with pytest.raises(InvalidInputError, match="empty container"):
        calibrate(
            testbed.GranularBed(
                material="sand",
                size_m=(0.13, 0.09, 0.07),
                fill_height_m=0.045,
                objects=[testbed.BuriedSphere(center_xy_m=(0.06, 0.045), radius_m=0.01, top_depth_m=0.01)],
            ),
            speed_fractions=(0.7,),
        )


@pytest.mark.slow  # five more packings settled and probed: minutes
@pytest.mark.usefixtures("isolated_bed_cache")
def test_testbed_null_packings_are_repacked_probed_kept_and_scored(tmp_path):
    """The rate rule's null packings on a test bed: the bed repacked with seeds seed+1...,
    probed along the MV* spiral in worker processes, kept in the work folder under their own
    names, and scored by the calibrated detector. These are too short for any fit (four small loops of
    armed probing each), so the rule refuses, after probing, for too few blocks."""
    testbed = pytest.importorskip("grains.testbed", exc_type=ImportError)
    from grains.threshold import InsufficientDataError

    bed = testbed.GranularBed(material="sand", size_m=(0.13, 0.09, 0.07), fill_height_m=0.045, seed=3)
    kw = {
        "speed_fractions": (0.7,),
        "advance_total_m": 0.03,
        "pattern_loops": 2,
        "depth_m": 0.03,
        "circle_radius_m": 0.01,
        "advance_m": 0.005,
    }
    with pytest.raises(InsufficientDataError, match="blocks"):
        calibrate(bed, progress=False, jobs=2, work_dir=tmp_path / "parts", false_alarms_per_hour=600.0, **kw)
    kept = sorted(f.name for f in (tmp_path / "parts").glob("*.npz"))
    assert kept == ["mv-0.7.npz"] + [f"null-seed-{s}-mv-0.7.npz" for s in range(4, 10)]
    streams = [np.load(tmp_path / "parts" / k)["force"] for k in kept]
    assert len({s.tobytes() for s in streams}) == 7  # seven packings, seven different streams
    assert all(s.shape == streams[0].shape and np.abs(s).max() > 0.05 for s in streams)


class _Huge:
    """A trajectory-like object whose numbers do not fit a float."""

    def __init__(self, n: int) -> None:
        self.circle_radius_m = self.advance_m = self.max_speed_m_s = n
        self.sample_rate_hz = self.speed_fraction = n


@pytest.mark.parametrize("args", [{"sample_rate_hz": 10**400}, {"trajectory": _Huge(10**400)}])
def test_a_number_too_large_for_a_float_is_a_typed_error(args):
    # Found by the fuzz test: float(10**400) raises OverflowError, which escaped untyped.
    with pytest.raises(InvalidInputError):
        Calibration.for_material("sand").check_compatible(**args)


def test_a_speed_fraction_too_large_for_a_float_is_a_typed_error():
    from grains.calibration import _check_fractions

    with pytest.raises(InvalidInputError, match="speed_fractions"):
        _check_fractions([10**400])


def test_the_worker_runner_beats_while_workers_run_and_reports_each_done(tmp_path):
    import sys

    from grains.calibration import _run_workers

    cmd = [sys.executable, "-c", "import sys, time; time.sleep(0.6 if sys.argv[1].endswith('slow.json') else 0.0)"]
    jobs = [(name, tmp_path / f"{name}.json") for name in ("slow", "fast")]
    done, beats = [], []
    _run_workers(cmd, jobs, 2, done.append, heartbeat=lambda names, s: beats.append((names, s)), heartbeat_s=0.2)
    assert sorted(done) == ["fast", "slow"]
    # a beat every 0.2 s or more while any ran, naming those running, the slow one to the last
    assert beats and beats[-1][0] == ["slow"]
    assert all(names and set(names) <= {"fast", "slow"} for names, _ in beats)
    times = [s for _, s in beats]
    assert times[0] >= 0.2 and all(b - a >= 0.2 for a, b in zip(times, times[1:], strict=False))
