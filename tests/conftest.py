"""Shared test helpers: seeded force-like signals and an isolated test-bed cache."""

from __future__ import annotations

import numpy as np
import pytest


def periodic_force(
    m: int, period: float, noise: float, seed: int, offset: float = 3.0
) -> tuple[np.ndarray, np.ndarray]:
    """A noisy periodic force-like signal on the inputs 1..m (the detector's grid)."""
    rng = np.random.default_rng(seed)
    t = np.arange(1, m + 1, dtype=np.float64)
    phase = 2 * np.pi * t / period
    y = (
        offset
        + 0.8 * np.sin(phase)
        + 0.3 * np.cos(2 * phase + 0.4)
        + 0.15 * np.sin(3 * phase)
        + noise * rng.standard_normal(m)
    )
    return t, y


@pytest.fixture(scope="module")
def isolated_bed_cache(tmp_path_factory):
    """Points the test bed's cache of settled beds at a fresh folder for one test module."""
    mp = pytest.MonkeyPatch()
    mp.setenv("GRAINS_CACHE_DIR", str(tmp_path_factory.mktemp("grains-cache")))
    yield
    mp.undo()
