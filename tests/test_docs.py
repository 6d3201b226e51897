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


def test_cli_generated_demo(tmp_path):
    proc = subprocess.run(
        [sys.executable, "-m", "grains", "demo", "--source", "generated", "--out", str(tmp_path)],
        capture_output=True,
        text=True,
        cwd=ROOT,
    )
    assert proc.returncode == 0, proc.stderr
    assert "GENERATED" in proc.stdout and "STOP at sample" in proc.stdout
    assert (tmp_path / "demo_generated.png").stat().st_size > 10_000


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
