"""The build: `cargo test` and the extension's build compile the shared dependencies once."""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


def _features(*args: str) -> dict[str, set[str]]:
    """Each crate of a `cargo tree` resolution with the features it is built with."""
    out = subprocess.run(
        ["cargo", "tree", "--offline", "--prefix", "none", "-f", "{p} [{f}]", *args],
        cwd=ROOT,
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    crates: dict[str, set[str]] = {}
    for line in out.splitlines():
        if "[" not in line:
            continue
        name = line.split(" [", 1)[0].replace(" (*)", "").strip()
        feats = line[line.index("[") + 1 : line.rindex("]")]
        crates.setdefault(name, set()).update(f for f in feats.split(",") if f)
    return crates


@pytest.mark.skipif(shutil.which("cargo") is None, reason="needs the Rust toolchain")
def test_the_tests_and_the_extension_build_their_shared_crates_with_one_feature_set():
    # A crate built with other features in `cargo test` than in the extension's build is
    # compiled twice, with everything above it (faer, nalgebra, rapier3d: minutes). The
    # extension's tree (pyo3, numpy) and the tests' (the dev-dependencies) are unified by the
    # features named in crates/grains-core/Cargo.toml; a new dependency can undo that.
    ext = _features("-p", "grains-py", "--features", "testbed", "-e", "normal,build")
    tests = _features("-p", "grains-core", "-p", "grains-testbed", "-e", "normal,build,dev")
    shared = sorted(set(ext) & set(tests))
    assert any(c.startswith("rapier3d ") for c in shared) and any(c.startswith("faer ") for c in shared)
    differ = {c: sorted(ext[c] ^ tests[c]) for c in shared if ext[c] != tests[c]}
    assert not differ, f"features that only one build turns on (name them in crates/grains-core/Cargo.toml): {differ}"
