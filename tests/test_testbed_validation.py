"""The validation suite's measurements (issue 11): the estimators on known geometry, the page
and its --check, and short runs on the real bed (the full ones are ``grains validate-bed``)."""

from __future__ import annotations

import dataclasses
import json
import threading
import types

import numpy as np
import pytest

import grains

testbed = pytest.importorskip(
    "grains.testbed", reason="extension built without the 'testbed' feature", exc_type=ImportError
)

from grains.cli import main  # noqa: E402
from grains.testbed import GranularBed  # noqa: E402
from grains.testbed import validation as V  # noqa: E402

pytestmark = pytest.mark.usefixtures("isolated_bed_cache")


def _fcc(n: int) -> np.ndarray:
    base = np.array([[0, 0, 0], [0.5, 0.5, 0], [0.5, 0, 0.5], [0, 0.5, 0.5]])
    return np.array([b + [i, j, k] for i in range(n) for j in range(n) for k in range(n) for b in base], float)


def test_q6_tells_a_crystal_from_a_random_packing():
    pts = _fcc(6)
    inner = np.all((pts > 1.5) & (pts < 4.5), axis=1)
    q = V.q6_values(pts, 0.75)  # the 12 neighbours at 0.707
    assert np.median(q[inner]) == pytest.approx(0.5745, abs=0.002)  # FCC: 0.575
    # The same lattice jittered by ±25 % of its spacing is no crystal any more.
    rng = np.random.default_rng(0)
    jittered = pts + rng.uniform(-0.25, 0.25, pts.shape) * 0.707
    assert np.median(V.q6_values(jittered, 0.9)[inner]) < 0.45
    # A point without neighbours has no q6.
    assert np.isnan(V.q6_values(np.array([[0.0, 0, 0], [10.0, 0, 0]]), 1.0)).all()


@pytest.mark.parametrize("angle", [20.0, 30.0, 38.0])
def test_repose_angle_of_a_known_slope(angle):
    # A heap of 2 mm "grains": a plateau against the back wall, then a straight slope.
    d, width = 0.002, 0.04
    rng = np.random.default_rng(1)
    x = rng.uniform(0, 0.15, 40000)
    y = rng.uniform(0, width, x.size)
    h = np.clip(0.05 - np.tan(np.radians(angle)) * (x - 0.03), 0, 0.05)
    z = rng.uniform(0, 1, x.size) * h - d / 2
    keep = h > 0
    got = V.repose_angle_deg(np.c_[x[keep], y[keep], z[keep]], d, width)
    assert got == pytest.approx(angle, abs=1.5)


def test_bands_hold_inside_only():
    b = V.Band(30, 35, "x")
    assert b.holds(30) and b.holds(34.9) and not b.holds(29.9) and not b.holds(float("nan"))
    assert V.Band(None, 0.05, "x").holds(0.01) and not V.Band(None, 0.05, "x").holds(0.06)
    assert V.Band(1.2, None, "x").text("") == "≥ 1.2"
    # Every check has a band for every preset.
    assert all(set(per) == set(testbed.MATERIALS) for per in V.BANDS.values())


def _part(material: str, value: float, bed_model: int | None = testbed.BED_MODEL) -> dict:
    check = V.Check("repose_angle", material, value, V.BANDS["repose_angle"][material], "°", "angle of repose", "d")
    doc = {"profile": "quick", "material": material, "settings": V.engine_settings(), "checks": V.as_dicts([check])}
    return doc if bed_model is None else {**doc, "bed_model": bed_model}


def test_the_page_is_made_from_its_json_and_checked(tmp_path, capsys):
    out = tmp_path / "testbed-validation.md"
    folder = tmp_path / "testbed-validation"
    folder.mkdir()
    (folder / "sand.json").write_text(json.dumps(_part("sand", 31.0)))
    (folder / "soybean.json").write_text(json.dumps(_part("soybean", 20.0)))
    # Both materials are measured already: the command only writes the page.
    assert main(["validate-bed", "--material", "sand", "--out", str(out), "--quiet"]) == 0
    text = out.read_text()
    assert "## sand" in text and "## soybean" in text
    assert "| angle of repose | 31.0° | 30–35° | pass |" in text
    assert "| angle of repose | 20.0° | 23–29° | **fail** |" in text
    assert "1 of 1 checks within their band" in text and "0 of 1 checks" in text
    assert main(["validate-bed", "--check", "--out", str(out)]) == 0
    (folder / "soybean.json").write_text(json.dumps(_part("soybean", 24.0)))
    assert main(["validate-bed", "--check", "--out", str(out)]) == 2
    assert "out of date" in capsys.readouterr().err
    (folder / "soybean.json").write_text("{not json")
    assert main(["validate-bed", "--check", "--out", str(out)]) == 2
    assert main(["validate-bed", "--material", "gravel", "--out", str(out)]) == 2


def test_the_page_names_the_bed_model_and_a_part_of_another_is_measured_again(tmp_path, monkeypatch, capsys):
    out = tmp_path / "testbed-validation.md"
    folder = tmp_path / "testbed-validation"
    folder.mkdir()
    (folder / "sand.json").write_text(json.dumps(_part("sand", 31.0)))
    (folder / "soybean.json").write_text(json.dumps(_part("soybean", 24.0, bed_model=None)))
    (folder / "grain_size.json").write_text(
        json.dumps([{"size_m": 0.006, "seed": 0, "ratios": [1.0] * 6, "sd_over_mean": 0.05, "n_grains": 10}])
    )
    assert main(["validate-bed", "--check", "--out", str(out)]) == 2  # no page yet
    measured = []
    monkeypatch.setattr(V, "run", lambda m, profile, only=None, log=None: measured.append(m) or [])
    assert main(["validate-bed", "--material", "sand", "--material", "soybean", "--out", str(out), "--quiet"]) == 0
    # sand is this bed's and is kept; soybean names no model: measured again, and stamped
    assert measured == ["soybean"]
    assert json.loads((folder / "soybean.json").read_text())["bed_model"] == testbed.BED_MODEL
    assert "measured on an earlier bed model (not recorded)" in capsys.readouterr().out
    # --only on a part of another model would drop its other checks: refused, unless --force
    (folder / "sand.json").write_text(json.dumps(_part("sand", 31.0, bed_model=None)))
    assert main(["validate-bed", "--material", "sand", "--only", "repose_angle", "--out", str(out)]) == 2
    assert measured == ["soybean"] and "--force" in capsys.readouterr().err
    (folder / "soybean.json").write_text(json.dumps(_part("soybean", 24.0, bed_model=testbed.BED_MODEL - 1)))
    assert main(["validate-bed", "--material", "cat_litter", "--out", str(out), "--quiet"]) == 0
    text = out.read_text()
    assert f"Measured on bed model {testbed.BED_MODEL}, this one." in text
    old = testbed.BED_MODEL - 1
    assert f"**Measured on bed model {old}, not this one ({testbed.BED_MODEL}): out of date.**" in text
    # --render writes the page from the parts and measures nothing, whatever their model
    (folder / "soybean.json").write_text(json.dumps(_part("soybean", 26.0, bed_model=None)))
    assert main(["validate-bed", "--check", "--out", str(out)]) == 2
    before = list(measured)
    assert main(["validate-bed", "--render", "--out", str(out), "--quiet"]) == 0
    assert main(["validate-bed", "--check", "--out", str(out)]) == 0 and measured == before
    assert "| angle of repose | 26.0° |" in out.read_text()
    assert main(["validate-bed", "--render", "--check", "--out", str(out)]) == 2
    assert "| 6 mm | earlier (out of date) | 1 | 1.00 |" in text  # a grain-size run without a model


def test_the_wedge_front_is_where_half_the_surface_has_failed_not_its_farthest_grain():
    from grains.testbed.checks import surface_front_m

    # grains on a 3 mm lattice: x 0–9 cm ahead of the probe, three rows within ±1 cm of the
    # drag line and one outside it, ten layers up to z = 5.4 cm
    x, yy, z = np.meshgrid(np.arange(0, 0.09, 0.003), [0.055, 0.06, 0.065, 0.08], np.arange(10) * 0.006, indexing="ij")
    p = np.c_[x.ravel(), yy.ravel(), z.ravel()]
    failed = p[:, 0] < 0.045 - 1e-9
    # one grain near the far wall slipped, and grains off the line failed farther: neither counts
    failed |= (np.abs(p[:, 0] - 0.081) < 1e-9) & (np.abs(p[:, 1] - 0.06) < 1e-9) & (p[:, 2] > 0.05)
    failed |= p[:, 1] > 0.07
    assert surface_front_m(p, failed, 0.0, 0.06, 0.006, 0.09) == pytest.approx(0.045)
    # a front below the surface layer does not count either: only the top 1.5 grains
    deep = failed | ((p[:, 2] < 0.03) & (p[:, 0] < 0.07))
    assert surface_front_m(p, deep, 0.0, 0.06, 0.006, 0.09) == pytest.approx(0.045)
    # a front that the far wall (or the region's edge) cuts off is not measured
    assert np.isnan(surface_front_m(p, failed, 0.0, 0.06, 0.006, 0.045))
    assert np.isnan(surface_front_m(p, p[:, 0] < 1.0, 0.0, 0.06, 0.006, 0.09))


def test_a_front_not_found_is_stored_as_null_and_shown_as_not_found():
    band = V.BANDS["wedge_reach"]["sand"]
    check = V.Check("wedge_reach", "sand", float("nan"), band, "× theory", "failure-wedge reach", "no front")
    assert not check.passed
    (stored,) = V.as_dicts([check])
    assert stored["value"] is None and stored["passed"] is False
    doc = json.loads(json.dumps({**_part("sand", 31.0), "checks": [stored]}, allow_nan=False))
    assert "| failure-wedge reach | not found | 0.8–1.2 | **fail** | no front |" in V.render_from_dicts({"sand": doc})


def test_only_measures_those_checks_again_and_keeps_the_others(tmp_path, monkeypatch, capsys):
    out = tmp_path / "testbed-validation.md"
    folder = tmp_path / "testbed-validation"
    folder.mkdir()
    doc = _part("sand", 31.0)
    packing = V.Check("packing_fraction", "sand", 0.61, V.BANDS["packing_fraction"]["sand"], "", "packing fraction")
    doc["checks"] = V.as_dicts([packing]) + doc["checks"] + V.as_dicts([dataclasses.replace(packing, name="q6_median")])
    (folder / "sand.json").write_text(json.dumps(doc))
    asked = []

    def run(m, profile, only=None, log=None):
        asked.append((m, profile.name, only))
        return [V.Check("repose_angle", m, 33.0, V.BANDS["repose_angle"][m], "°", "angle of repose", "again")]

    monkeypatch.setattr(V, "run", run)
    args = ["validate-bed", "--quick", "--material", "sand", "--out", str(out), "--quiet"]
    assert main([*args, "--only", "repose_angle"]) == 0
    assert asked == [("sand", "quick", ["repose_angle"])]
    checks = json.loads((folder / "sand.json").read_text())["checks"]
    # the one measured again is replaced where it was; the others are kept as they were
    assert [(c["name"], c["value"]) for c in checks] == [
        ("packing_fraction", 0.61),
        ("repose_angle", 33.0),
        ("q6_median", 0.61),
    ]
    assert "| angle of repose | 33.0° | 30–35° | pass |" in out.read_text()
    # without --only a part measured already on this model is not measured again
    assert main(args) == 0 and len(asked) == 1
    # a misspelt check, or a part of the other profile (its other checks were measured otherwise): refused
    assert main([*args, "--only", "repose"]) == 2
    assert "unknown check(s) 'repose'" in capsys.readouterr().err
    assert main(["validate-bed", "--material", "sand", "--out", str(out), "--only", "repose_angle"]) == 2
    assert "'quick' profile, not 'full'" in capsys.readouterr().err
    assert len(asked) == 1 and len(json.loads((folder / "sand.json").read_text())["checks"]) == 3


def test_two_runs_of_other_checks_of_one_material_keep_each_others_figures(tmp_path, monkeypatch, capsys):
    out = tmp_path / "testbed-validation.md"
    folder = tmp_path / "testbed-validation"
    folder.mkdir()
    (folder / "sand.json").write_text(json.dumps(_part("sand", 31.0)))
    args = ["validate-bed", "--quick", "--material", "sand", "--out", str(out), "--quiet"]
    band = V.BANDS["packing_fraction"]["sand"]

    def run(m, profile, only=None, log=None):
        # while this run measures, another (--only q6_median) finishes and writes the part
        other = json.loads((folder / "sand.json").read_text())
        other["checks"].append(V.as_dicts([V.Check("q6_median", m, 0.2, band, "", "q6", "other run")])[0])
        (folder / "sand.json").write_text(json.dumps(other))
        return [V.Check("packing_fraction", m, 0.61, band, "", "packing fraction", "this run")]

    monkeypatch.setattr(V, "run", run)
    assert main([*args, "--only", "packing_fraction"]) == 0
    checks = json.loads((folder / "sand.json").read_text())["checks"]
    assert [c["name"] for c in checks] == ["repose_angle", "q6_median", "packing_fraction"]
    page = out.read_text()  # in the checks' own order, not the order the runs wrote them in
    assert page.index("| angle of repose") < page.index("| packing fraction") < page.index("| q6 |")

    # a part the other run left unreadable: said, and the checks read before are kept
    def broken(m, profile, only=None, log=None):
        (folder / "sand.json").write_text('{"checks": [')
        return [V.Check("repose_angle", m, 32.0, V.BANDS["repose_angle"][m], "°", "angle of repose", "")]

    monkeypatch.setattr(V, "run", broken)
    assert main([*args, "--only", "repose_angle"]) == 0
    assert "changed while measuring and cannot read it" in capsys.readouterr().out
    checks = json.loads((folder / "sand.json").read_text())["checks"]
    assert [(c["name"], c["value"]) for c in checks] == [
        ("repose_angle", 32.0),
        ("q6_median", 0.2),
        ("packing_fraction", 0.61),
    ]
    assert not list(folder.glob(".*.tmp"))  # written whole, through a file of its own
    monkeypatch.setattr(V, "run", run)
    # with --force only the checks named are kept, as before
    assert main([*args, "--only", "packing_fraction", "--force"]) == 0
    assert [c["name"] for c in json.loads((folder / "sand.json").read_text())["checks"]] == ["packing_fraction"]


def test_a_run_waits_for_the_part_while_another_rereads_and_replaces_it(tmp_path, monkeypatch):
    fcntl = pytest.importorskip("fcntl")
    out = tmp_path / "testbed-validation.md"
    folder = tmp_path / "testbed-validation"
    folder.mkdir()
    (folder / "sand.json").write_text(json.dumps(_part("sand", 31.0)))
    band = V.BANDS["packing_fraction"]["sand"]
    measured = threading.Event()

    def run(m, profile, only=None, log=None):
        measured.set()
        return [V.Check("packing_fraction", m, 0.61, band, "", "φ", "")]

    monkeypatch.setattr(V, "run", run)
    args = ["validate-bed", "--quick", "--material", "sand", "--out", str(out), "--quiet", "--only", "packing_fraction"]
    done: list[int] = []
    t = threading.Thread(target=lambda: done.append(main(args)), daemon=True)
    with open(folder / ".sand.lock", "a") as held:  # another run, between its re-read and its replace
        fcntl.flock(held, fcntl.LOCK_EX)
        t.start()
        assert measured.wait(30)
        t.join(0.5)
        assert t.is_alive()  # waiting for the lock, not writing
        # the other run replaces the part meanwhile, with a check of its own
        other = _part("sand", 31.0)
        other["checks"].append(V.as_dicts([V.Check("q6_median", "sand", 0.2, band, "", "q6", "other run")])[0])
        (folder / "sand.json").write_text(json.dumps(other))
        fcntl.flock(held, fcntl.LOCK_UN)
    t.join(30)
    assert done == [0]
    # this run read the part again once it held the lock: the other run's check is kept
    assert [c["name"] for c in json.loads((folder / "sand.json").read_text())["checks"]] == [
        "repose_angle",
        "q6_median",
        "packing_fraction",
    ]


def test_the_grain_size_table_gives_the_mean_ratio_and_its_error_over_packings():
    run = {"size_m": 0.005, "sd_over_mean": 0.05, "n_grains": 10, "bed_model": testbed.BED_MODEL}
    runs = [{**run, "seed": s, "ratios": [r, 1.0, 1.0, None, 1.0, 1.0]} for s, r in enumerate((1.2, 1.4, 1.9))]
    (row,) = [line for line in V.render_grain_size(runs) if line.startswith("| 5 mm")]
    # mean 1.5, sd 0.3606, standard error 0.3606 / sqrt(3) = 0.208; a bin with no data: –
    assert row.startswith(f"| 5 mm | {testbed.BED_MODEL} | 3 | 1.50 ± 0.21 | 1.00 ± 0.00 | 1.00 ± 0.00 | – |")


def test_figures_over_packings_give_each_their_mean_and_a_t_interval():
    # mean 8.70; sd 4.4193; t(0.975, 2) = 4.3027; half-width 4.3027 * 4.4193 / sqrt(3) = 10.98
    text = V._over_packings([13.8, 6.3, 6.0], " %", 1)
    assert text == "3 packings: 13.8, 6.3, 6.0 %; mean 8.7 % ± 11.0 (95 %)"
    assert V.FULL.drag_packings >= 3 and V.QUICK.drag_packings == 1
    for bad in (0, 1.5, True):
        with pytest.raises(grains.InvalidInputError, match="drag_packings"):
            V.Profile("bad", drag_packings=bad)


def test_a_convergence_over_packings_is_the_change_of_the_mean_drag_with_its_t_interval():
    # two packings: 1.0 → 1.1 N and 2.0 → 2.0 N; means 1.5 → 1.55 N, midpoint 1.525: 3.28 %, the
    # mean of the changes over that midpoint (+6.56, 0 %); t(0.975, 1) = 12.706, their sd 4.637,
    # half-width 12.706 * 4.637 / sqrt(2) = 41.7
    value, detail = V._convergence([1.0, 2.0], [1.1, 2.0], ("4000/s", "twice that"))
    assert value == pytest.approx(0.05 / 1.525)
    assert detail == (
        "F = 1.000, 1.100; 2.000, 2.000 N at 4000/s, twice that; mean 1.500 → 1.550 N; "
        "changes over the mean, 2 packings: +6.6, +0.0 %; mean +3.3 % ± 41.7 (95 %)"
    )
    # a fall reads as one: the value is the size of the change, the detail its sign
    value, detail = V._convergence([1.1, 2.0], [1.0, 2.0], ("a", "b"))
    assert value == pytest.approx(0.05 / 1.525) and "mean -3.3 % ± 41.7" in detail
    # opposite changes cancel: a noisy, converged drag does not read as unconverged
    assert V._convergence([1.0, 1.0], [1.1, 0.9], ("a", "b"))[0] == pytest.approx(0.0, abs=1e-12)
    assert V._convergence([1.0], [1.1], ("500 Hz", "1000 Hz")) == (
        pytest.approx(0.1 / 1.05),
        "F = 1.000 N at 500 Hz, 1.100 N at 1000 Hz",
    )
    with pytest.raises(ValueError):
        V._convergence([1.0, 2.0], [1.0], ("a", "b"))
    assert V.FULL.convergence_packings >= 3 and V.QUICK.convergence_packings == 1
    with pytest.raises(grains.InvalidInputError, match="convergence_packings"):
        V.Profile("bad", convergence_packings=0)


def test_the_convergence_checks_pair_each_packing_with_its_own_finer_and_stiffer_runs(monkeypatch):
    base = V.engine_settings()
    made: list[tuple[int, dict]] = []

    class Bed:  # a bed whose drag is set by its packing (seed), its substeps and its contacts
        def __init__(self, material, size_m, fill_height_m, seed=0, sim=None):
            self.material = testbed.MATERIALS[material] if isinstance(material, str) else material
            self.size_m, self.surface_height_m_, self.seed = size_m, fill_height_m, seed
            self.sim = dict(sim or {})
            self.n_grains_ = 1
            made.append((seed, self.sim))

        def settle(self):
            return self

        def with_sim(self, **kw):
            return Bed(self.material, self.size_m, self.surface_height_m_, self.seed, {**self.sim, **kw})

        def grains_(self):
            return np.array([[0.05, 0.05, 0.03]]), None, None

        def grain_volumes_(self):
            return np.array([1e-4])

        def _require_settled(self, what):
            stiff = self.sim.get("contact_hz", base["contact_hz"]) > base["contact_hz"]
            phi = 0.57 if stiff and self.seed == 0 else 0.60  # packing 0 settles looser when stiff
            if self.size_m != V.FULL.drag_bed_size:
                phi = 0.5  # not a drag bed
            return types.SimpleNamespace(solid_fraction=lambda lo, hi, n, seed: (phi, phi + 0.01))

        def run_probe(self, path, depth_m, progress):
            f = 1.0 + self.seed  # packings 0, 1, 2: 1, 2, 3 N
            rate = self.sim.get("substeps", base["substeps"]) / self.sim.get("dt_s", base["dt_s"])
            if rate > base["substeps"] / base["dt_s"]:
                f *= 1.02  # twice the substeps per second (2N, and the stiff bed's): +2 %
            if self.sim.get("contact_hz", base["contact_hz"]) > base["contact_hz"]:
                f *= 1.1 if self.seed == 0 else 1.0  # stiffer contacts: +10 % on packing 0 only
            return types.SimpleNamespace(xy_m=path, force_magnitude_n=np.full(len(path), f))

    monkeypatch.setattr(V, "GranularBed", Bed)
    profile = dataclasses.replace(
        V.FULL, checks=("convergence_substeps", "convergence_stiffness", "convergence_packing")
    )
    substeps, stiffness, packing = V.run("sand", profile)
    # N against 2N on the same packings: +2 % on each, so the mean drag moves 2 %
    assert substeps.value == pytest.approx(0.02 / 1.01)
    assert "F = 1.000, 1.020; 2.000, 2.040; 3.000, 3.060 N at 4000/s, twice that" in substeps.detail
    # 2f against 2N: +10 % on packing 0 only, of a 6.12 N total: 0.102 / mean 2.057
    assert stiffness.value == pytest.approx(0.102 / 3 / (2.04 + 0.102 / 6))
    assert "changes over the mean, 3 packings: +5.0, +0.0, +0.0 %; mean +1.7 %" in stiffness.detail
    assert "settled at 2f: another packing per seed" in stiffness.detail
    stiff_seeds = [seed for seed, sim in made if sim.get("contact_hz", base["contact_hz"]) > base["contact_hz"]]
    # each packing's stiff bed settled anew from its own seed, once for both checks that use it
    assert stiff_seeds == [0, 1, 2]
    # the net packing fraction of each drag bed against its stiff bed's: 0.60 → 0.57 on packing 0
    assert packing.value == pytest.approx(0.01 / 0.595)
    assert packing.detail.startswith("φ = 0.600, 0.570; 0.600, 0.600; 0.600, 0.600 at 500 Hz, 1000 Hz;")
    assert "changes over the mean, 3 packings: -5.0, +0.0, +0.0 %" in packing.detail
    # the stiffness check alone (it is compared at 2N, so it makes the 2N drags itself)
    (alone,) = V.run("sand", dataclasses.replace(V.FULL, checks=("convergence_stiffness",)))
    assert alone == stiffness


def test_a_drag_is_averaged_over_the_profiles_window_of_travel_and_its_trend_is_per_cm():
    class Bed:  # a bed whose drag rises by 1 % of 1 N per mm of travel, whatever the speed
        def run_probe(self, path, depth_m, progress):
            travel = path[:, 0] - path[0, 0]
            return types.SimpleNamespace(xy_m=path, force_magnitude_n=1.0 + 10.0 * travel)

    long = V.Profile("long", drag_length_m=0.12, drag_bed_size_m=(0.28, 0.12, 0.09), drag_window_m=(0.06, 0.11))
    drag = V._drag(long, Bed(), 0.04, 0.02, 0.06)
    assert drag.travel_m.min() >= 0.06 and drag.travel_m.max() <= 0.11 and np.ptp(drag.travel_m) > 0.049
    assert drag.mean() == pytest.approx(1.0 + 10.0 * 0.085, rel=1e-3)
    assert drag.trend_per_cm() == pytest.approx(0.1 / drag.mean(), rel=1e-9)  # 0.1 N per cm over its mean
    half = V._drag(V.QUICK, Bed(), 0.04, 0.02, 0.06)  # no window: the second half of the 3 cm drag
    assert half.travel_m.min() == pytest.approx(0.015, abs=4e-4)
    assert half.travel_m.max() == pytest.approx(0.03, abs=4e-4)
    assert V.FULL.drag_window_m is not None and V.FULL.drag_bed_size_m is not None
    assert "6–11 cm of travel in a 12 cm drag" == V.FULL.window_text
    assert V.FULL.wedge_length == 0.04 and V.QUICK.wedge_length == V.QUICK.drag_length_m
    bad = [
        {"drag_window_m": (0.05, 0.05)},
        {"drag_window_m": (0.01, 0.05)},  # past the 4 cm drag
        {"drag_length_m": 0.13},  # does not fit in the 16 cm bed
        {"drag_length_m": 0.13, "drag_bed_size_m": (0.28, 0.12, 0.09), "wedge_length_m": 0.25},
    ]
    for kw in bad:
        with pytest.raises(grains.InvalidInputError):
            V.Profile("bad", **kw)


@pytest.mark.slow
def test_the_speed_and_depth_checks_are_means_over_their_packings():
    profile = V.Profile(
        "two packings",
        bed_size_m=(0.12, 0.10, 0.07),
        fill_height_m=0.05,
        drag_length_m=0.03,
        drag_bed_size_m=(0.14, 0.10, 0.07),  # the drags in a bed of their own, over a window
        drag_window_m=(0.01, 0.03),
        depths_m=(0.025, 0.04),
        drag_packings=2,
        checks=("speed_independence", "depth_exponent"),
    )
    speed, depth = V.run("sand", profile)
    assert "over 1–3 cm of travel in a 3 cm drag; the force's trend there" in speed.detail
    assert "%/cm at MV 0.7 (mean over the packings)" in speed.detail
    for c, unit in ((speed, " %"), (depth, "")):
        head, _, tail = c.detail.partition("2 packings: ")
        each = [float(v) for v in tail.split(unit + ";")[0].split(", ")]
        scale, rounding = (100, 0.051) if c is speed else (1, 0.0051)  # the digits printed
        assert len(each) == 2 and each[0] != each[1], c.detail
        assert abs(scale * c.value - np.mean(each)) < rounding, c.detail
    # the forces of both packings are given: two pairs at MV 0.2, 0.7 and two rows of depths
    for c in (speed, depth):
        forces = c.detail.removeprefix("F = ").split(" N at")[0]
        assert [len(row.split(", ")) for row in forces.split("; ")] == [2, 2], c.detail


@pytest.mark.parametrize("name", ["testbed-validation.md", "testbed-validation-full.md"])
def test_the_shipped_page_matches_its_figures(name):
    from pathlib import Path

    page = Path(__file__).resolve().parents[1] / "docs" / name
    assert page.exists()
    assert main(["validate-bed", "--check", "--out", str(page)]) == 0


def test_each_profile_has_its_own_default_page(tmp_path, monkeypatch):
    import shutil
    from pathlib import Path

    docs = Path(__file__).resolve().parents[1] / "docs"
    for name in ("testbed-validation", "testbed-validation-full"):
        (tmp_path / "docs" / name).mkdir(parents=True)
        shutil.copy(docs / name / "sand.json", tmp_path / "docs" / name / "sand.json")
    monkeypatch.chdir(tmp_path)
    assert main(["validate-bed", "--render", "--quiet"]) == 0
    assert not (tmp_path / "docs" / "testbed-validation.md").exists()
    full = (tmp_path / "docs" / "testbed-validation-full.md").read_text()
    assert "Generated by `grains validate-bed` (profile `full`)" in full
    assert main(["validate-bed", "--render", "--quick", "--quiet"]) == 0
    quick = (tmp_path / "docs" / "testbed-validation.md").read_text()
    assert "Generated by `grains validate-bed --quick` (profile `quick`)" in quick
    assert main(["validate-bed", "--check", "--quick"]) == 0 and main(["validate-bed", "--check"]) == 0


def test_the_inertial_number_and_mu_of_i_follow_their_definitions():
    # 6 mm grains at MV 0.2 (17.9 mm/s), 4 cm deep, φ 0.6: γ̇ = 1.79/s, √(φ g h / 2) = 0.343 m/s
    i = V.inertial_number(0.2 * V.V_MAX_M_S, 0.006)
    assert i == pytest.approx(0.2 * V.V_MAX_M_S / 0.01 * 0.006 / np.sqrt(0.6 * 9.81 * 0.02))
    assert 0.030 < i < 0.032
    assert V.inertial_number(0.4 * V.V_MAX_M_S, 0.003) == pytest.approx(i)  # I ∝ v d
    mu_s, mu_2, i_0 = V.MU_I_CONSTANTS
    assert V.mu_of_i(0.0) == mu_s and V.mu_of_i(1e9) == pytest.approx(mu_2)
    assert V.mu_of_i(i_0) == pytest.approx((mu_s + mu_2) / 2)
    # finer grains, a smaller rise between the same speeds
    assert 1 < V.mu_i_ratio(0.7, 0.2, 0.0013) < V.mu_i_ratio(0.7, 0.2, 0.006)
    for bad in ((0.0, 0.006), (0.02, -1.0), (float("nan"), 0.006)):
        with pytest.raises(grains.InvalidInputError):
            V.inertial_number(*bad)
    with pytest.raises(grains.InvalidInputError):
        V.mu_of_i(float("nan"))


def test_the_page_gives_mu_of_i_for_the_bed_and_for_the_granule_it_stands_for():
    sand = V.rate_note(V.MATERIALS["sand"])
    assert "11.6 % above MV 0.2's for these 6 mm grains" in sand
    assert "3.8 % for the 1.3 mm granule" in sand and "×4.5" in sand
    assert "true to size" in V.rate_note(V.MATERIALS["soybean"])


def _sweep_record(**kw):
    rec = {"material": "sand", "grain_d_m": 0.006, "contact_scale": 1.0, "seed": 0, "mv": 0.2}
    rec.update({"mean_n": 2.0, "trend_per_cm": 0.01, "phi": 0.6, **kw})
    return rec


def test_the_speed_sweep_is_paired_by_packing_and_compares_settings_by_welch():
    recs = []
    for seed, (slow, fast) in enumerate(((2.0, 2.2), (1.9, 2.15), (2.1, 2.3))):
        recs += [_sweep_record(seed=seed, mean_n=slow), _sweep_record(seed=seed, mv=0.7, mean_n=fast)]
    for seed, (slow, fast) in enumerate(((2.0, 2.4), (2.0, 2.5))):
        recs += [_sweep_record(seed=seed, contact_scale=2.0, mean_n=slow)]
        recs += [_sweep_record(seed=seed, contact_scale=2.0, mv=0.7, mean_n=fast)]
    page = "\n".join(V.render_speed_sweep([V.SweepDrag.from_dict(r) for r in recs]))
    ratios = [2.2 / 2.0, 2.15 / 1.9, 2.3 / 2.1]
    assert ", ".join(f"{r:.3f}" for r in ratios) in page  # each packing over its own slow drag
    assert f"| {np.mean(ratios):.3f} ± " in page
    assert "## sand, 6 mm grains, contact frequency ×2" in page and "2 packings" in page
    from scipy import stats

    p = stats.ttest_ind(ratios, [1.2, 1.25], equal_var=False).pvalue
    assert f"Welch's t-test p = {p:.2g}" in page


@pytest.mark.parametrize(
    "bad",
    [
        {"mv": 1.5},
        {"mean_n": float("nan")},
        {"mean_n": -1.0},
        {"phi": 1.2},
        {"seed": "zero"},
        {"contact_scale": 0.0},
        {"grain_d_m": None},
    ],
)
def test_a_bad_speed_sweep_record_is_a_typed_error(bad):
    with pytest.raises(grains.InvalidInputError):
        V.SweepDrag.from_dict(_sweep_record(**bad))
    rec = _sweep_record()
    del rec["phi"]
    with pytest.raises(grains.InvalidInputError):
        V.SweepDrag.from_dict(rec)


def test_the_shipped_speed_page_matches_its_drags():
    from pathlib import Path

    root = Path(__file__).resolve().parents[1] / "docs"
    files = sorted((root / "testbed-speed").glob("*.jsonl"))
    assert files
    drags = [V.SweepDrag.from_dict(json.loads(line)) for f in files for line in f.read_text().splitlines() if line]
    assert (root / "testbed-speed.md").read_text() == "\n".join(V.render_speed_sweep(drags))


# -- the real bed, short ----------------------------------------------------------------------


@pytest.fixture(scope="module")
def sand_bed():
    return GranularBed(material="sand", size_m=(0.12, 0.10, 0.07), fill_height_m=0.05).settle()


def test_the_settled_bed_is_a_random_packing_not_a_crystal(sand_bed):
    q6 = V.q6_median(sand_bed)
    phi = V.packing_fraction(sand_bed)
    mean, worst, n = sand_bed._settled.overlap_stats()
    print(
        f"\nsand: q6 median {q6:.3f}, packing fraction {phi:.3f}, overlap {100 * mean:.2f} % (max {100 * worst:.1f} %)"
    )
    assert q6 < 0.45  # the old soybean bed: 0.52
    # The band is 0.58–0.64. Bed model 4's soft contacts let the grains sink 4–5 % of a diameter
    # into each other and packed this bed to 0.76; model 5's stiffer ones pack it to 0.594, the
    # grains 0.9 % of a diameter into each other, most of it from grains that sank into each
    # other as they landed between two 4 ms settling steps; model 6 settles in 1 ms steps: 0.584,
    # 0.35 %. Required here: a random packing, neither loose nor sunk into itself, and no
    # more overlap than soft contacts under a few grains' weight make (model 5's 0.9 % fails).
    assert 0.55 <= phi <= 0.66
    assert mean < 0.006
    # The surface is levelled at the fill height (strike-off).
    assert abs(sand_bed.surface_height_m_ - 0.05) < sand_bed.material.grain_diameter_m


def test_the_net_solid_fraction_counts_the_soft_contacts_overlap_once(sand_bed):
    net, counted = V.solid_fraction(sand_bed, 200_000)
    again = V.solid_fraction(sand_bed, 200_000)
    other = V.solid_fraction(sand_bed, 200_000, seed=1)
    print(f"\nsand: net {net:.4f}, counted {counted:.4f}, whole grains {V.packing_fraction(sand_bed):.4f}")
    assert again == (net, counted) and other != again  # seeded points
    # The same points counting an overlap twice estimate what the grains' volumes give
    # (whole grains by their centres: the box's cut grains differ, by a few thousandths).
    assert counted == pytest.approx(V.packing_fraction(sand_bed), abs=0.01)
    # The grains touch, so they overlap somewhere, and by little: a mean overlap of 0.35 % of a
    # diameter fills 0.01 % of the box (on model 5, sand's validation bed: 0.64 %).
    assert 0 < counted - net < 0.002
    assert abs(other[0] - net) < 0.005  # standard error 0.0011 each
    with pytest.raises(grains.InvalidInputError):
        sand_bed._settled.solid_fraction((0.1, 0.0, 0.0), (0.0, 0.1, 0.1), 10, 0)
    for bad in (0, 10**9 + 1, 2.5, True):
        with pytest.raises(grains.InvalidInputError, match="n_points"):
            V.solid_fraction(sand_bed, bad)
    with pytest.raises(grains.InvalidInputError, match="seed"):
        V.solid_fraction(sand_bed, 10, seed=-1)


def test_angular_sand_stands_steeper_than_round_soybeans():
    prof = V.QUICK
    sand = V.check_repose(testbed.MATERIALS["sand"], prof)
    soy = V.check_repose(testbed.MATERIALS["soybean"], prof)
    print(f"\nrepose: sand {sand.value:.1f}°, soybean {soy.value:.1f}°")
    assert sand.value > soy.value + 1.0
    # Spheres slumped to 18–20°. Angular sand: 25.7° with bed model 4's soft contacts, 23.5° with
    # model 5's stiffer ones, 26.2° settled and slumped in model 6's 1 ms steps (soybean 23.4°;
    # the band is 30–35°: docs/testbed-validation.md).
    assert sand.value > 24.0
