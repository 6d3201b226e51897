"""The README's examples run as written, the stubs match the extension, the CLI works."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


def readme_blocks(lang: str) -> list[str]:
    """The README's code blocks in ``lang``, except those marked ``<!-- not run ... -->``."""
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    found = re.findall(rf"(<!-- not run[^>]*-->\n)?```{lang}\n(.*?)```", text, flags=re.S)
    return [code for marker, code in found if not marker]


def test_readme_python_examples_run(capsys):
    blocks = readme_blocks("python")
    assert len(blocks) >= 4
    namespace: dict[str, object] = {}
    for block in blocks:
        exec(compile(block, "README.md", "exec"), namespace)  # noqa: S102
    out = capsys.readouterr().out
    assert "438.6" in out and "stop at sample" in out


def test_readme_quick_start_has_two_commands():
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    section = text.split("## Quick start", 1)[1]
    block = re.search(r"```sh\n(.*?)```", section, flags=re.S).group(1)
    commands = [line for line in block.splitlines() if line.strip() and not line.startswith("#")]
    assert commands == ["./dev demo", "./dev test"]


def test_stubs_match_the_extension():
    pytest.importorskip("mypy")
    proc = subprocess.run(
        [sys.executable, "-m", "mypy.stubtest", "grains._grains"], capture_output=True, text=True, cwd=ROOT
    )
    assert proc.returncode == 0, proc.stdout[-4000:]


def test_cli_generated_demo(tmp_path, capsys, saved_figures):
    # In process, so that the figure can be read back (`python -m grains` itself runs in
    # test_cli_info).
    import numpy as np

    import grains
    from conftest import line_labelled, vertical_lines
    from grains.cli import EXIT_OK, main
    from grains.demo import generated_stream

    assert main(["demo", "--source", "generated", "--out", str(tmp_path)]) == EXIT_OK
    out = capsys.readouterr().out
    # What the demo ran, independently: the paper's detector on the generated stream.
    s = generated_stream(seed=0)
    want = grains.ProximityDetector(threshold=3.9, period_samples=s.period_samples).run(s.t_s, s.fx_n, s.fy_n)
    stop = want.stop_index
    assert stop is not None and stop > s.ramp_start  # it alarms on the ramp, not before
    assert "GENERATED" in out and f"STOP at sample {stop} " in out
    assert (tmp_path / "demo_generated.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # The figure shows that run: |f| and the GP mean (top), z and z̄ (bottom), the stop line
    # at the stop sample's time on both.
    ax_f, ax_z = saved_figures["demo_generated.png"].axes
    np.testing.assert_array_equal(line_labelled(ax_f, "|f| measured").get_xdata(), s.t_s)
    np.testing.assert_array_equal(line_labelled(ax_f, "|f| measured").get_ydata(), want.force_magnitude_n)
    np.testing.assert_array_equal(line_labelled(ax_f, "GP mean").get_ydata(), want.mean)
    np.testing.assert_array_equal(line_labelled(ax_z, "z").get_ydata(), want.z)
    assert list(line_labelled(ax_z, "threshold z̄ = 3.9").get_ydata()) == [3.9, 3.9]
    for ax in (ax_f, ax_z):
        assert vertical_lines(ax, "stop") == [s.t_s[stop]]
        assert vertical_lines(ax, "contact") == []


def test_cli_info():
    proc = subprocess.run([sys.executable, "-m", "grains", "info"], capture_output=True, text=True, cwd=ROOT)
    assert proc.returncode == 0 and proc.stdout.startswith("grains ")


def test_results_page_matches_the_committed_study():
    """docs/results.md's tables are the ones made from docs/results/summary.json, and the
    figures it shows exist."""
    from grains.experiments import fill_results_page

    page = ROOT / "docs" / "results.md"
    summary = ROOT / "docs" / "results" / "summary.json"
    if not summary.exists():
        pytest.skip("no study committed yet")
    import json

    text = page.read_text(encoding="utf-8")
    doc = json.loads(summary.read_text(encoding="utf-8"))
    assert text.count("<!-- table:") >= 4
    assert fill_results_page(text, doc) == text, "regenerate the tables: grains results-page docs/results.md"
    for fig in re.findall(r"!\[[^\]]*\]\(([^)]+)\)", text):
        assert (page.parent / fig).exists(), fig
