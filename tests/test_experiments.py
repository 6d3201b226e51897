"""Detection trials and studies on the test bed: results on disk, resuming, the executors."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

testbed = pytest.importorskip(
    "grains.testbed", reason="extension built without the 'testbed' feature", exc_type=ImportError
)

import grains  # noqa: E402
from conftest import capture_figures, line_labelled, stored_calibration, vertical_lines  # noqa: E402
from grains import InvalidInputError, calibrate  # noqa: E402
from grains.experiments import (  # noqa: E402
    FixedAlarm,
    Outcome,
    Profile,
    Record,
    TrialResult,
    TrialSpec,
    groups_markdown,
    material_trials,
    outcome_at,
    run_study,
    run_trial,
    study_trials,
    summarize,
    threshold_sweep,
)
from grains.experiments.spec import DETECTION_DISTANCES_M, Z_LEVELS  # noqa: E402
from grains.experiments.study import _store_result, _stored_result  # noqa: E402
from grains.replay import replay  # noqa: E402

pytestmark = pytest.mark.usefixtures("isolated_bed_cache")

# A small bed, a fast spiral (MV 0.7, window 2 loops) and a probe 2 cm deep (half the time a
# sample of 3 cm takes) so that a trial takes seconds.
SMALL = {"bed_size_m": (0.16, 0.09, 0.07), "fill_height_m": 0.045, "depth_m": 0.02}


#: The toy calibration's settings: one speed, 4 loops, so two 2-loop patterns and one scored,
#: at the trials' depth.
TOY_CAL = {
    "speed_fractions": (0.7,),
    "advance_total_m": 0.04,
    "pattern_loops": 2,
    "depth_m": SMALL["depth_m"],
    "threshold_rule": "paper_max",
}


def _toy_bed() -> testbed.GranularBed:
    return testbed.GranularBed(material="sand", size_m=SMALL["bed_size_m"], fill_height_m=SMALL["fill_height_m"])


@pytest.fixture(scope="module")
def cal() -> grains.Calibration:
    """A calibration made on the small bed itself (:data:`TOY_CAL`; a toy: its z̄, 4.00 on bed
    model 6, is the largest z of 250 samples, so the detector stops at the first high z after it
    arms, and a longer run exceeds it about half the time). One-loop patterns are no shorter
    way: a GP fitted on one loop of this smooth drag predicts the next with a tiny noise level,
    and z̄ comes out at 50. Stored with the test beds (``./dev test-beds``; 500 samples of
    probing otherwise), and re-made by the slow
    :func:`test_the_stored_toy_calibration_is_what_calibrate_makes`."""
    return stored_calibration(_toy_bed(), **TOY_CAL)


@pytest.mark.slow  # 500 samples of probing
def test_the_stored_toy_calibration_is_what_calibrate_makes(cal):
    made = calibrate(_toy_bed(), progress=False, **TOY_CAL).calibration
    assert dataclasses.replace(made, created_utc=cal.created_utc) == cal


def _spec(**kw) -> TrialSpec:
    return TrialSpec(material="sand", object_x_m=0.12, start_gap_m=0.025, **SMALL, **kw)


@pytest.fixture(scope="module")
def object_trial(tmp_path_factory, cal):
    """The object trial on packing 1, run once for the module (it takes a minute): its result,
    the folder holding its log, figure and stored result (as a study stores it, so the study
    test below resumes after it), and the figures saved."""
    out = tmp_path_factory.mktemp("study")
    with pytest.MonkeyPatch.context() as mp:
        figures = capture_figures(mp)
        r = run_trial(_spec(seed=1, trial_id="a-object"), cal, out_dir=out, figure=True, progress=False)
    _store_result(out / "a-object.json", r)
    return r, out, figures


def test_trial_with_a_cylinder_stops_before_contact_and_logs_replay_identically(object_trial, cal):
    r, out, saved_figures = object_trial
    # Seeded and deterministic: this packing's run stops before contact. GRAINS arms at sample
    # 264 (the window of 251 after a lead-in of 13) and alarms at 302, 5 samples before the
    # probe reaches the cylinder (sample 307), with ζ = 0.89 cm (bed model 6, the probe 2 cm
    # deep; on model 5 it alarmed at 298 with ζ = 1.28 cm); the band is ±2 mm, two samples of the
    # probe's travel at MV 0.7.
    assert r.stop_index is not None and not r.collided
    assert r.stop_index < r.contact_index
    assert r.sensing_range_m == pytest.approx(0.0089, abs=0.002)
    assert r.sensing_range_m == pytest.approx(r.gap_at_stop_m + testbed.PROBE_RADIUS_M)
    # What is returned is what is stored, and reads back equal.
    assert TrialResult.from_json(json.loads(json.dumps(r.to_json()))) == r
    # replaying the saved log through a fresh detector gives the live run's decisions
    log = testbed.ProbeLog.load(out / "a-object.npz")
    rr = replay(log.t_s, log.force_xy_n, cal.detector())
    np.testing.assert_array_equal(rr.z, log.z)
    assert list(rr.state) == list(log.state)
    assert rr.stop_index == log.stop_index
    # The figure shows this run: (a) |f|, (c) z against z̄, the stop and contact lines at
    # their samples' times on (a)–(c), and (d) the probe's path.
    assert (out / "a-object.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    ax_a, ax_b, ax_c, ax_d = saved_figures["a-object.png"].axes
    np.testing.assert_array_equal(line_labelled(ax_a, "|f| measured").get_xdata(), log.t_s)
    np.testing.assert_array_equal(line_labelled(ax_a, "|f| measured").get_ydata(), log.force_magnitude_n)
    np.testing.assert_array_equal(line_labelled(ax_c, "z").get_ydata(), log.z)
    assert list(line_labelled(ax_c, f"z̄ = {r.threshold:.2f}").get_ydata()) == [r.threshold] * 2
    for ax in (ax_a, ax_b, ax_c):
        assert vertical_lines(ax, "stop") == [log.t_s[r.stop_index]]
        assert vertical_lines(ax, "contact") == [log.t_s[r.contact_index]]
    path = line_labelled(ax_d, "probe path")
    np.testing.assert_array_equal(np.c_[path.get_xdata(), path.get_ydata()], log.xy_m)
    # The run went on past the alarm; the stop is its first alarm before contact.
    end = len(log) if log.contact_index is None else log.contact_index
    over = np.flatnonzero(np.nan_to_num(log.z[:end], nan=-np.inf) >= r.threshold)
    assert r.stop_index == (int(over[0]) if len(over) else None)
    assert r.collided == (r.stop_index is None and log.contact_index is not None)
    # for the ROC: the first sample where the gap fell below each d, as the log has it
    g = np.where(np.isfinite(log.gap_m[:end]), log.gap_m[:end], np.inf)
    assert r.gap_first_below == tuple(
        int(np.flatnonzero(g < d)[0]) if (g < d).any() else None for d in DETECTION_DISTANCES_M
    )
    assert r.gap_first_below[0] is not None and r.z_upcrossings is None  # the probe came within 5 mm
    # The same run at other thresholds, from its records, as from the log itself.
    assert outcome_at(r, r.threshold) == Outcome(
        stop_index=r.stop_index, sensing_range_m=r.sensing_range_m, collided=r.collided, alarm=r.stop_index is not None
    )
    never = outcome_at(r, r.max_z + 1)
    assert never.stop_index is None and never.collided == (log.contact_index is not None)
    fmag = log.force_magnitude_n[:end]
    for f in (0.5 * fmag.max(), 0.9 * fmag.max(), 15.0):
        o = outcome_at(r, f, signal="force")
        k = np.flatnonzero(fmag >= f)
        assert o.stop_index == (int(k[0]) if len(k) else None)
        if len(k):
            assert o.sensing_range_m == pytest.approx(log.gap_m[k[0]] + testbed.PROBE_RADIUS_M)


def test_a_trial_told_to_stop_at_the_alarm_ends_there(object_trial, cal, tmp_path):
    # The object trial again, with a force threshold at half its median drag so that the alarm
    # comes within the first samples, and stop_on_alarm (the demo's run): the probe stops at
    # the alarm, and what it measured up to there is the unstopped run's, bit for bit.
    _, out, _ = object_trial
    full = testbed.ProbeLog.load(out / "a-object.npz")
    f_alarm = 0.5 * float(np.median(full.force_magnitude_n))
    expected = int(np.flatnonzero(full.force_magnitude_n >= f_alarm)[0])
    spec = _spec(seed=1, trial_id="a-stopped", detector="force", force_threshold_n=f_alarm)
    r = run_trial(spec, cal, out_dir=tmp_path, progress=False, stop_on_alarm=True)
    assert r.stop_index == expected and r.samples == expected + 1 < r.planned_samples
    assert r.contact_index is None and not r.collided
    assert r.sensing_range_m == pytest.approx(full.gap_m[expected] + testbed.PROBE_RADIUS_M)
    log = testbed.ProbeLog.load(r.log)
    np.testing.assert_array_equal(log.force_xy_n, full.force_xy_n[: r.samples])
    np.testing.assert_array_equal(log.xy_m, full.xy_m[: r.samples])


def test_study_writes_each_result_and_resumes(object_trial, cal):
    # A study of one packing (seed 1) whose object trial was run and stored before (by the
    # fixture): it runs the control and a trial started 5 mm from the cylinder (it touches it
    # before the detector arms: a collision) in two worker processes, and returns all three.
    first, out, _ = object_trial
    close = TrialSpec(material="sand", object_x_m=0.12, start_gap_m=0.005, seed=1, trial_id="a-close", **SMALL)
    # The control's path is 7 mm shorter than the object trial's (a fifth fewer samples to
    # probe; a study pairs them, this test need not).
    control = TrialSpec(
        material="sand", object_x_m=0.12, start_gap_m=0.018, seed=1, trial_id="a-empty", empty=True, **SMALL
    )
    trials = [_spec(seed=1, trial_id="a-object"), control, close]
    seen = []
    res = run_study(trials, {"sand": cal}, out, workers=2, progress=False, on_result=seen.append)
    assert [r.trial for r in res] == ["a-object", "a-empty", "a-close"]
    assert sorted(r.trial for r in seen) == ["a-close", "a-empty"]
    assert res[0] == first
    assert res[2].collided and res[2].stop_index is None and res[2].samples < 100
    for t in trials:
        stored = json.loads((out / f"{t.name()}.json").read_text())
        assert stored["trial"] == t.name()
    empty = next(r for r in res if r.empty)
    # The control has nothing to touch: the probe runs the whole planned path (352 samples)
    # through the sham-buried packing, and on past its alarm: a false alarm at sample 288, 24
    # after arming, its largest z 4.40 above the toy z̄ of 4.00 (bed model 6, 2 cm deep; on
    # model 5 at 280, z 4.12 above 3.73): the paper's rule, z̄ the largest z of one calibration
    # run, is exceeded by a run as long about half the time.
    assert empty.spec.sham and not empty.collided and empty.contact_index is None
    assert empty.samples == empty.planned_samples == 352
    assert empty.false_alarm and empty.stop_index == 288 and empty.sensing_range_m is None
    assert empty.max_z > empty.threshold
    # its crossings of each z level (for the operating curve): one or more at every level up to
    # its largest z, none above it (left out)
    up = np.asarray(empty.z_upcrossings)
    below_max = [u for u in Z_LEVELS if u <= empty.max_z]
    assert len(up) == len(below_max) and up.min() >= 1
    assert empty.gap_first_below is None
    # a second run skips both (nothing is submitted: the executor is never made)
    again = run_study(trials, {"sand": cal}, out, workers=1, progress=False, on_result=seen.append)
    assert len(seen) == 2 and again == res
    # a stored result of another spec under the same name is stale: that trial runs again (the
    # short one)
    f = out / "a-close.json"
    stale = json.loads(f.read_text())
    stale["spec"]["seed"] = 99
    f.write_text(json.dumps(stale))
    again = run_study(trials, {"sand": cal}, out, workers=1, progress=False, on_result=seen.append)
    assert [r.trial for r in seen[2:]] == ["a-close"] and json.loads(f.read_text())["spec"]["seed"] == 1
    assert again[2].samples == res[2].samples and again[2].contact_index == res[2].contact_index
    # so is one stored before results recorded what the ROC and the operating curve read
    for name, key in (("a-object", "gap_first_below"), ("a-empty", "z_upcrossings")):
        p = out / f"{name}.json"
        assert _stored_result(p) is not None
        older = json.loads(p.read_text())
        del older[key]
        p.write_text(json.dumps(older))
        assert _stored_result(p) is None
    # and one counted on another grid of detection distances or z levels: it would be misread
    for name, key in (("a-object", "detection_distances_m"), ("a-empty", "z_levels")):
        r = next(x for x in res if x.trial == name)
        p = out / f"{name}.json"
        p.write_text(json.dumps(r.to_json()))
        assert _stored_result(p) is not None
        other = json.loads(p.read_text())
        assert len(other[key]) > 1
        other[key] = [v * 2 for v in other[key]]
        p.write_text(json.dumps(other))
        assert _stored_result(p) is None
    g = summarize(res)["sand"]
    assert g["trials"] == 2 and g["empty_runs"] == 1
    # the object run stops in time; the one started 5 mm away collides; the control alarmed
    assert g["false_alarms"] == 1 and g["collisions"] == 1


@pytest.mark.slow  # dask is an optional extra (grains[cluster]); the process pool is tested above
def test_study_on_a_dask_local_cluster(tmp_path, cal):
    distributed = pytest.importorskip("dask.distributed")
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=True, dashboard_address=None) as lc:
        res = run_study([_spec(seed=3, trial_id="d-object")], {"sand": cal}, tmp_path, scheduler=lc.scheduler_address)
    assert res[0].trial == "d-object" and (tmp_path / "d-object.json").exists()
    # Seeded: this packing's run stops before contact, at sample 291 of 307, with ζ = 1.98 cm
    # (band ±2 mm, two samples of travel at MV 0.7; the probe 3 cm deep: 299, 1.18 cm).
    d = res[0]
    assert d.stop_index is not None and not d.collided and d.stop_index < d.contact_index
    assert d.sensing_range_m == pytest.approx(0.0198, abs=0.002)


def test_bad_trials():
    with pytest.raises(InvalidInputError, match="detector"):
        TrialSpec(material="sand", detector="magic")
    with pytest.raises(InvalidInputError, match="start_gap_m"):
        TrialSpec(material="sand", start_gap_m=-1)
    with pytest.raises(InvalidInputError, match="unique"):
        run_study([_spec(trial_id="x"), _spec(trial_id="x")], {}, "unused")


def test_material_trials_share_packings_and_positions():
    t = material_trials("sand", n=6, packings=3, n_empty=2)
    objs = [x for x in t if not x.empty]
    empties = [x for x in t if x.empty]
    assert [x.seed for x in objs] == [1000, 1001, 1002, 1000, 1001, 1002]
    assert len(empties) == 2
    assert [(e.object_x_m, e.object_dy_m, e.seed) for e in empties] == [
        (o.object_x_m, o.object_dy_m, o.seed) for o in objs[:2]
    ]
    assert all(e.sham for e in empties)  # dug and refilled where the trial's cylinder goes
    assert not any(o.sham for o in objs)  # a trial buries its cylinder: nothing to sham
    # a trial stored before sham burials were kept is the same trial (not stale); a control is not
    for x in (objs[0], empties[0]):
        old = {k: v for k, v in x.to_json().items() if k != "sham"}
        assert (TrialSpec.from_json(old) == x) is (not x.empty)
    assert len({(o.object_x_m, o.object_dy_m) for o in objs}) == 6
    # more controls than trials: control j >= n on packing j % packings at a position of its
    # own; no two controls are the same run (the bed is deterministic: that would repeat one)
    both = material_trials("sand", n=2, packings=2, n_empty=5)
    many = [x for x in both if x.empty]
    assert [x.seed for x in many] == [1000, 1001, 1000, 1001, 1000]
    assert [(x.object_x_m, x.seed) for x in many[:2]] == [(x.object_x_m, x.seed) for x in both if not x.empty]
    assert len({(x.seed, x.object_x_m, x.object_dy_m) for x in many}) == 5
    assert all(abs(x.object_x_m - 0.20) <= 0.01 and abs(x.object_dy_m) <= 0.01 for x in many)
    # the trials' positions do not depend on the number of controls
    assert [x for x in both if not x.empty] == [x for x in material_trials("sand", n=2, packings=2) if not x.empty]
    # the non-optimal-MV trials repeat the same packings and positions
    mv = material_trials("sand", n=6, packings=3, n_empty=0, speed_fraction=0.5, tag="-mv")
    assert [(x.seed, x.object_x_m) for x in mv] == [(o.seed, o.object_x_m) for o in objs]
    for bad in ({"n": 0}, {"packings": 0}, {"n_empty": -1}, {"n": 2.5}):
        with pytest.raises(InvalidInputError):
            material_trials("sand", **{"n": 6, **bad})


def test_full_study_plan():
    full = Profile.named(False)
    t = study_trials(full, tune_on="soybean")
    names = [x.name() for x in t]
    # issue 14's size: 60 trials and 150 controls per material on 30 packings
    assert len(names) == len(set(names)) == 4 * (60 + 150) + 10
    assert sum(1 for x in t if x.material == "cat_litter" and x.speed_fraction == 0.5) == 10
    assert len({x.seed for x in t if x.material == "sand"}) == 30
    # the same cylinder positions in every material
    pos = {
        m: [(x.object_x_m, x.object_dy_m) for x in t if x.material == m and not x.empty and x.speed_fraction is None]
        for m in full.materials
    }
    assert all(p == pos["sand"] for p in pos.values())
    # 150 controls are 150 different runs (a repeated one would add no independent probing)
    runs = {(x.seed, x.object_x_m, x.object_dy_m) for x in t if x.material == "sand" and x.empty}
    assert len(runs) == 150
    assert full.with_trials(4) == Profile(4, 0.10, full.materials, packings=4, empty_runs=10, off_optimal_trials=4)
    paper = study_trials(Profile.paper())
    assert len(paper) == 4 * (20 + 5) + 10
    # a material to tune the force baseline on that is not in the study adds its empty runs
    extra = study_trials(dataclasses.replace(full, materials=("sand",)), tune_on="soybean")
    assert sum(1 for x in extra if x.material == "soybean") == 150 and all(
        x.empty for x in extra if x.material == "soybean"
    )
    with pytest.raises(InvalidInputError):
        full.with_trials(0)


def _result(name, *, empty, z_records, force_records, contact, threshold=4.0, material="sand", mv=None):
    """A trial result as run_trial makes it, for a made-up run (gaps in m, R = probe radius)."""
    spec = TrialSpec(material=material, trial_id=name, empty=empty, speed_fraction=mv)
    r = TrialResult(
        trial=name,
        spec=spec,
        speed_fraction=0.7 if mv is None else mv,
        threshold=threshold,
        sensing_range_m=None,
        collided=False,
        false_alarm=False,
        stop_index=None,
        stop_t_s=None,
        contact_index=contact,
        gap_at_stop_m=None,
        alarm_episodes=0,
        scored_samples=750,
        max_z=max(v for _, v, _ in z_records),
        fixed_alarm=None,
        max_force_n=max(f[1] for f in force_records),
        z_records=tuple(Record(*x) for x in z_records),
        force_records=tuple(Record(*x) for x in force_records),
        samples=1000,
        planned_samples=1000,
        wall_s=1.0,
        run_wall_s=1.0,
        software_version=grains.__version__,
    )
    o = outcome_at(r, threshold)
    return dataclasses.replace(
        r,
        stop_index=o.stop_index,
        sensing_range_m=o.sensing_range_m,
        collided=o.collided,
        false_alarm=empty and o.alarm,
        alarm_episodes=int(o.alarm),
    )


def test_outcomes_baselines_and_sweep_from_records():
    R = testbed.PROBE_RADIUS_M
    # z records: [index, running max, gap]; the object run crosses 4 at a gap of 3 cm, 8 at 1 cm
    a = _result(
        "a",
        empty=False,
        z_records=[[250, 1.0, 0.08], [700, 4.5, 0.03], [900, 8.0, 0.01]],
        force_records=[[0, 2.0, 0.10], [950, 16.0, 0.002]],
        contact=960,
    )
    assert a.sensing_range_m == pytest.approx(0.03 + R) and not a.collided
    assert outcome_at(a, 9.0) == Outcome(stop_index=None, sensing_range_m=None, collided=True, alarm=False)
    assert outcome_at(a, 6.0).sensing_range_m == pytest.approx(0.01 + R)
    assert outcome_at(a, 15.0, signal="force").stop_index == 950
    assert outcome_at(a, 1.0, signal="force").stop_index == 0  # stops at once
    with pytest.raises(InvalidInputError, match="signal"):
        outcome_at(a, 1.0, signal="torque")
    e = _result("e", empty=True, z_records=[[250, 4.2, 0.1]], force_records=[[0, 1.5, 0.1]], contact=None)
    assert e.stop_index == 250 and e.sensing_range_m is None and not e.collided
    g = summarize([a, e], force_thresholds=(15.0, 20.0))
    assert g["sand"]["trials"] == 1 and g["sand"]["false_alarms"] == 1 and g["sand"]["zeta_m"] == [a.sensing_range_m]
    assert g["sand@force15N"]["zeta_m"] == [pytest.approx(0.002 + R)] and g["sand@force15N"]["false_alarms"] == 0
    assert g["sand@force20N"]["collisions"] == 1
    sweep = threshold_sweep([a, e], factors=(1.0, 1.2, 2.5))["sand"]
    assert [row["false_alarms"] for row in sweep] == [1, 0, 0]
    assert [row["collisions"] for row in sweep] == [0, 0, 1]
    assert sweep[1]["zeta_median_m"] == pytest.approx(0.01 + R)
    # an alarm no z crossing explains (force limit, model fault) stops the run at any z̄
    f = dataclasses.replace(a, fixed_alarm=FixedAlarm(100, 0.09))
    assert outcome_at(f, 9.0).stop_index == 100 and outcome_at(f, 9.0).sensing_range_m == pytest.approx(0.09 + R)
    assert outcome_at(f, 15.0, signal="force").stop_index == 950
    # a threshold given twice is one group, counted once
    assert summarize([a], force_thresholds=(15.0, 15.0, 15))["sand@force15N"]["trials"] == 1
    md = groups_markdown(g)
    # 0 collisions in 1 trial: 0–98 % (Clopper–Pearson); 1 false alarm in 12 s of scored probing
    assert "| sand | z̄ = 4.00 | 1 | 3.5 cm (3.5–3.5) | 0 (0–98) % | 0 / 0 / 0 / 0 | 0 |" in md
    assert "| sand force20N | 20 N | 1 | – | 1 (3–100) % | 1 / 1 / 1 / 1 |" in md
    assert g["sand"]["false_alarms_per_hour"] == pytest.approx([300.0, 7.6, 1671.5], rel=1e-3)
    assert g["sand"]["false_alarm_run_rate"] == pytest.approx([1.0, 0.025, 1.0], abs=1e-3)


def test_a_stop_that_takes_time_can_still_collide():
    """After the alarm the arm goes on for the latency, then brakes from MV · Vmax over v²/2a:
    trial ``a`` alarms at z̄ = 8 at sample 900, 60 samples (0.96 s) before contact at 960."""
    from grains.experiments.summary import DEFAULT_STOP_LATENCY_S, collided_after_stop

    a = _result(
        "a", empty=False, z_records=[[250, 1.0, 0.08], [900, 8.0, 0.01]], force_records=[[0, 2.0, 0.1]], contact=960
    )
    late = outcome_at(a, 8.0)
    assert late.stop_index == 900 and not late.collided
    assert not collided_after_stop(a, late) and DEFAULT_STOP_LATENCY_S == 0.05
    assert not collided_after_stop(a, late, latency_s=0.5)
    assert collided_after_stop(a, late, latency_s=1.0)  # 62.5 samples go by before it brakes
    # braking at 0.01 m/s² from 0.0628 m/s takes 0.20 m: 196 samples of the path
    assert collided_after_stop(a, late, latency_s=0.0, deceleration_m_s2=0.01)
    assert not collided_after_stop(a, late, latency_s=0.0, deceleration_m_s2=0.1)  # 19.6 samples
    assert collided_after_stop(a, outcome_at(a, 9.0))  # no stop at all
    e = _result("e", empty=True, z_records=[[250, 4.2, 0.1]], force_records=[[0, 1.5, 0.1]], contact=None)
    assert not collided_after_stop(e, latency_s=0.5)
    with pytest.raises(InvalidInputError, match="latency_s"):
        collided_after_stop(a, latency_s=-1)
    with pytest.raises(InvalidInputError, match="deceleration"):
        collided_after_stop(a, deceleration_m_s2=0)


def test_detection_curve_and_study_statistics_from_results():
    """The detection curve counts the trials stopped at a gap of at least d; the statistics
    give the median ζ over packings, the effective trials, the lead of the alarm over contact
    and Holm-corrected comparisons between materials."""
    from grains.experiments import detection_curve, study_statistics
    from grains.experiments.summary import detection_markdown, statistics_markdown

    R = testbed.PROBE_RADIUS_M
    rs = []
    for i, gap in enumerate([0.004, 0.012, 0.025, 0.035]):  # stops at these gaps, contact at 960
        r = _result(f"s{i}", empty=False, z_records=[[800, 5.0, gap]], force_records=[[0, 2.0, 0.1]], contact=960)
        rs.append(dataclasses.replace(r, spec=dataclasses.replace(r.spec, seed=i % 2), gap_at_stop_m=gap))
    for i, gap in enumerate([0.001, 0.002, 0.003]):
        r = _result(
            f"b{i}",
            empty=False,
            z_records=[[900, 5.0, gap]],
            force_records=[[0, 2.0, 0.1]],
            contact=960,
            material="soybean",
        )
        rs.append(dataclasses.replace(r, spec=dataclasses.replace(r.spec, seed=i), gap_at_stop_m=gap))
    curve = detection_curve(rs, distances_m=(0.005, 0.02, 0.04))
    assert [row["detected"] for row in curve["sand"]] == [3, 2, 0]
    assert [row["detected"] for row in curve["soybean"]] == [0, 0, 0]
    assert curve["sand"][0]["p"] == pytest.approx([0.75, 0.194, 0.994], abs=1e-3)  # 3 of 4, Clopper-Pearson
    st = study_statistics(rs, n_resamples=200)
    sand = st["materials"]["sand"]
    assert sand["trials_stopped"] == 4 and sand["packings"] == 2
    assert sand["zeta_median_m"][0] == pytest.approx(np.median([0.004, 0.012, 0.025, 0.035]) + R)
    assert sand["zeta_median_m"][1] <= sand["zeta_median_m"][0] <= sand["zeta_median_m"][2]
    assert sand["alarm_to_contact_s"] == pytest.approx(160 / 62.5)  # stop 800, contact 960
    assert sand["loops_before_contact"] == pytest.approx(160 / 125.3, rel=1e-3)  # T at MV 0.7
    assert 0 < sand["effective_trials"] <= 4
    (pair,) = st["pairwise"]
    assert (pair["a"], pair["b"]) == ("sand", "soybean") and pair["holm"] == pair["pvalue"]  # one comparison
    assert pair["median_difference_m"] > 0
    # on the packings' medians: sand's 2 packings against soybean's 3
    from scipy.stats import mannwhitneyu

    sand_med = [np.median([0.004, 0.025]) + R, np.median([0.012, 0.035]) + R]
    soy_med = [0.001 + R, 0.002 + R, 0.003 + R]
    assert pair["pvalue_packings"] == pytest.approx(mannwhitneyu(sand_med, soy_med).pvalue)
    assert pair["holm_packings"] == pair["pvalue_packings"]
    doc = {"detection": curve, "statistics": st}
    assert "| sand | 75 % (19–99) | 50 % (7–93) | 0 % (0–60) |" in detection_markdown(doc)
    assert "| sand – soybean |" in statistics_markdown(doc)


def test_stored_results_of_the_study_read_back_and_summarize_as_stored():
    """The study's stored trials (docs/results) read as TrialResults, write back to the same
    JSON, and summarise to exactly the groups and sweep of its summary.json."""
    from pathlib import Path

    from grains.experiments import load_results

    root = Path(__file__).resolve().parents[1] / "docs" / "results"
    doc = json.loads((root / "summary.json").read_text(encoding="utf-8"))
    results = load_results(doc)
    assert len(results) == len(doc["trials"]) > 100
    for r, d in zip(results, doc["trials"], strict=True):
        back = r.to_json()
        back.pop("sample_rate_hz")  # recorded since; the stored trials are all at 62.5 Hz
        assert back["spec"].pop("sham") is False  # recorded since; no control of theirs was dug
        assert back == {"fixed_alarm": None, **d}  # the first trials were stored before it was
    groups = summarize(results, force_thresholds=doc["force_thresholds_n"])
    assert json.loads(json.dumps(groups)) == doc["groups"]
    assert json.loads(json.dumps(threshold_sweep(results))) == doc["threshold_sweep"]


def test_roc_and_operating_curve_from_paired_results():
    """Each trial is scored against its own control over the same samples (those before its gap
    first fell below d); the AUC is the Mann–Whitney statistic over them. The operating curve
    reads the controls' crossings and the trials' records at each z̄."""
    from grains.experiments import operating_curve, roc_by_distance
    from grains.experiments.summary import operating_markdown, roc_markdown

    R = testbed.PROBE_RADIUS_M
    first_below = (950, 880, 800, 650, 550, 450, 350)  # the gap falls below 0.5, 1, 2, ... 6 cm
    rs = []
    for i in range(4):  # four packings, a trial and its control on each
        o = _result(
            f"o{i}",
            empty=False,
            z_records=[[100, 2.0, 0.09], [600, 3.0 + i, 0.03], [900, 9.0, 0.008]],
            force_records=[[0, 2.0, 0.1]],
            contact=960,
        )
        rs.append(dataclasses.replace(o, spec=dataclasses.replace(o.spec, seed=i), gap_first_below=first_below))
        c = _result(
            f"c{i}",
            empty=True,
            z_records=[[100, 3.0, None], [700, 3.5, None]],
            force_records=[[0, 1.0, None]],
            contact=None,
        )
        rs.append(dataclasses.replace(c, spec=dataclasses.replace(c.spec, seed=i), z_upcrossings=(1,) * 26))
    roc = {row["d_m"]: row for row in roc_by_distance(rs, n_resamples=300)["sand"]}
    assert roc[0.02]["pairs"] == 4 and roc[0.02]["packings"] == 4 and roc[0.02]["left_out"] == 0
    # before sample 800: trials score 3, 4, 5, 6 and every control 3.5: 12 of 16 won
    assert roc[0.02]["auc"][0] == pytest.approx(0.75)
    assert roc[0.02]["auc"][1] <= 0.75 <= roc[0.02]["auc"][2]
    assert roc[0.02]["paired"][0] == pytest.approx(0.75)  # 3 of 4 beat their own control
    tpr_fpr = {u: (t, f) for u, t, f in roc[0.02]["roc"]}
    assert tpr_fpr[4.0] == (0.75, 0.0) and tpr_fpr[3.5] == (0.75, 1.0)
    assert roc[0.04]["auc"][0] == 0.0  # before sample 550 the trials (2.0) score below the controls (3.0)
    assert roc[0.01]["auc"][0] == pytest.approx(0.75)  # sample 880: the same records as 800
    assert roc[0.005]["auc"][0] == 1.0  # before 950 every trial has reached 9
    tie = [dataclasses.replace(r, z_records=(Record(600, 3.5, 0.03),)) if not r.empty else r for r in rs]
    assert roc_by_distance(tie, distances_m=(0.02,), n_resamples=10)["sand"][0]["auc"][0] == 0.5  # ties: ½

    # a second position on packing 0, whose control differs: each trial takes its own control
    o2 = _result("o-b", empty=False, z_records=[[600, 7.0, 0.03]], force_records=[[0, 2.0, 0.1]], contact=960)
    c2 = _result("c-b", empty=True, z_records=[[700, 0.5, None]], force_records=[[0, 1.0, None]], contact=None)
    at = {"seed": 0, "object_x_m": 0.205}
    more = [
        dataclasses.replace(o2, spec=dataclasses.replace(o2.spec, **at), gap_first_below=first_below),
        dataclasses.replace(c2, spec=dataclasses.replace(c2.spec, **at), z_upcrossings=()),
    ]
    # a trial without a control, and one whose control is a plain empty bed (not sham-buried),
    # are left out of the ROC
    lone = _result("lone", empty=False, z_records=[[600, 9.0, 0.03]], force_records=[[0, 2.0, 0.1]], contact=960)
    plain = _result("plain", empty=True, z_records=[[700, 0.1, None]], force_records=[[0, 1.0, None]], contact=None)
    for seed, r in ((9, lone), (8, lone)):
        more.append(dataclasses.replace(r, spec=dataclasses.replace(r.spec, seed=seed), gap_first_below=first_below))
    more.append(dataclasses.replace(plain, spec=dataclasses.replace(plain.spec, seed=8, sham=False), z_upcrossings=()))
    rs += more
    at2 = roc_by_distance(rs, distances_m=(0.02,), n_resamples=50)["sand"][0]
    # trials 3, 4, 5, 6, 7 against controls 3.5 ×4 and 0.5: 21 of 25; paired, 4 of 5 won
    assert at2["pairs"] == 5 and at2["packings"] == 4 and at2["left_out"] == 2
    assert at2["auc"][0] == pytest.approx(21 / 25) and at2["paired"][0] == pytest.approx(0.8)
    assert "0.84 (" in roc_markdown({"roc": {"sand": [at2]}}) and "paired 80 % of 5" in roc_markdown(
        {"roc": {"sand": [at2]}}
    )
    rs = rs[: -len(more)]
    # a trial without its control is left out of the ROC; it still counts in the operating curve
    lone = _result("lone", empty=False, z_records=[[600, 9.0, 0.03]], force_records=[[0, 2.0, 0.1]], contact=960)
    rs.append(dataclasses.replace(lone, spec=dataclasses.replace(lone.spec, seed=9), gap_first_below=first_below))
    with pytest.raises(InvalidInputError, match="recorded"):
        roc_by_distance(rs, distances_m=(0.07,))

    oc = operating_curve(rs)["sand"]
    assert oc["controls"] == 4 and oc["trials"] == 5
    hours = 4 * 750 / 62.5 / 3600
    row = {r["z"]: r for r in oc["curve"]}
    assert row[3.0]["false_alarms_per_hour"][0] == pytest.approx(4 / hours)  # one crossing per control
    assert row[4.0]["false_alarms_per_hour"][0] == 0.0
    # at z̄ = 4: trial 0 stops at sample 900 (gap 0.8 cm), the others at 600 (gap 3 cm)
    assert row[4.0]["stopped"][0] == 1.0
    assert row[4.0]["zeta_median_m"] == pytest.approx(0.03 + R)
    assert row[10.0]["stopped"][0] == 0.0 and row[10.0]["zeta_median_m"] is None  # all collide
    assert oc["calibrated"]["z"] == 4.0
    md = operating_markdown({"operating_curve": operating_curve(rs)})
    assert "| sand | 4 |" in md and "**4.00** (calibrated)" in md
    # results stored before the new fields: no ROC and no curve, said so on the page
    old = [dataclasses.replace(r, gap_first_below=None, z_upcrossings=None) for r in rs]
    assert roc_by_distance(old) == {} and operating_curve(old) == {}
    # results counted on other grids are left out too, and counted as left out
    regrid = [dataclasses.replace(r, detection_distances_m=(0.001,) * len(DETECTION_DISTANCES_M)) for r in rs]
    assert roc_by_distance(regrid) == {}
    relevel = [dataclasses.replace(r, z_levels=Z_LEVELS[:-1] + (99.0,)) for r in rs]
    assert operating_curve(relevel) == {}
    half = [r if r.empty or r.spec.seed % 2 else dataclasses.replace(r, detection_distances_m=(0.001,) * 7) for r in rs]
    assert roc_by_distance(half)["sand"][0]["left_out"] > roc_by_distance(rs)["sand"][0]["left_out"]
    assert "none in this summary" in roc_markdown({"roc": {}}) and "none in this summary" in operating_markdown({})
