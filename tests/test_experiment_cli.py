"""`grains experiment --quick` end to end through the command line: the trials on the shipped
default bed and calibration, the summary, the figures, and a second run that skips them. A file
of its own, so that the test runner's workers take it beside the other trial tests."""

from __future__ import annotations

import json

import numpy as np
import pytest

pytest.importorskip("grains.testbed", reason="extension built without the 'testbed' feature", exc_type=ImportError)

from conftest import line_labelled  # noqa: E402

pytestmark = pytest.mark.usefixtures("isolated_bed_cache")


# Two trials of about 500 samples on the default bed (several minutes of both cores): the study's
# process pool, resuming and summary are tested in CI by test_experiments.py on the small bed.
@pytest.mark.slow
def test_quick_experiment_end_to_end_through_the_cli(tmp_path, capsys, saved_figures):
    from grains.cli import EXIT_OK, main

    out = tmp_path / "exp"
    assert main(["experiment", "--quick", "--workers", "2", "--out", str(out), "--quiet"]) == EXIT_OK
    text = capsys.readouterr().out
    summary = json.loads((out / "summary.json").read_text())
    g = summary["groups"]["sand"]
    assert g["trials"] == 1 and g["empty_runs"] == 1
    assert "sand@force15N" in summary["groups"]
    assert summary["calibrations"]["sand"]["calibration"]["threshold"] > 0
    assert (out / "zeta_boxplot.png").exists() and (out / "threshold_sweep.png").exists()
    # The figures show the summary's numbers: the box plot's points are the sand trials' ζ
    # (cm), the sweep's median-ζ line the sweep's medians at its factors.
    (box,) = saved_figures["zeta_boxplot.png"].axes
    np.testing.assert_allclose(box.collections[0].get_offsets()[:, 1], 100 * np.asarray(g["zeta_m"]))
    assert [t.get_text() for t in box.get_xticklabels()] == ["sand"]
    sweep = summary["threshold_sweep"]
    top = saved_figures["threshold_sweep.png"].axes[0]
    assert top.get_title() == list(sweep)[0].replace("@", " ")
    median = line_labelled(top, "median ζ")
    rows = next(iter(sweep.values()))
    np.testing.assert_array_equal(median.get_xdata(), [r["factor"] for r in rows])
    want = [np.nan if r["zeta_median_m"] is None else 100 * r["zeta_median_m"] for r in rows]
    np.testing.assert_allclose(median.get_ydata(), want)
    assert (out / "trials" / "sand-00-object.json").exists()
    assert "median ζ" in text
    # run again: everything is skipped
    assert main(["experiment", "--quick", "--workers", "2", "--out", str(out), "--quiet"]) == EXIT_OK
    assert "2 done before, 0 to run" in capsys.readouterr().err
