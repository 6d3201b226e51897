"""Shared test helpers: seeded force-like signals and an isolated test-bed cache."""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import numpy as np
import pytest

#: Test files that run a loop against the clock (fake devices feeding samples at 62.5 Hz over
#: loopback sockets and pseudo-terminals, silence and missed-period bounds of tens of ms). They
#: are marked ``realtime``: ``./dev test`` runs them on their own after the others, because on a
#: machine whose cores are all busy with physics their feeder threads miss the deadlines they
#: measure.
REALTIME_FILES = {"test_rig_devices.py", "test_rig_ur.py", "test_rig_loop.py", "test_rig_cli.py", "test_live.py"}

#: ``./dev test`` re-runs a realtime test (at most twice) that ended in a silence or overrun
#: stop it did not inject: the machine was late, not the code. A test marked ``injects_fault``
#: expects one particular fail-safe, so it is never re-run: another one in its place is a fault.
NEVER_RERUN = pytest.mark.flaky(reruns=0)


#: The test files that run the test bed for minutes, longest first. ``./dev test`` gives each
#: file to one worker (``--dist loadfile``), in the order collected: these go first, so that the
#: short files fill the other worker meanwhile instead of one long file running alone at the
#: end. Only the order changes, not what runs.
LONG_FILES = (
    "test_testbed_physics.py",  # about 200 s of one worker on the 2-core EPYC
    "test_experiments.py",  # 150 s
    "test_calibration.py",  # 130 s
    "test_testbed.py",
    "test_testbed_validation.py",
    "test_gp_vs_sklearn.py",
    "test_rig_sim.py",
)


def pytest_collection_modifyitems(config, items):
    for item in items:
        if item.path.name in REALTIME_FILES:
            item.add_marker(pytest.mark.realtime)
        if item.get_closest_marker("injects_fault") is not None:
            item.add_marker(NEVER_RERUN)
    rank = {name: k for k, name in enumerate(LONG_FILES)}
    items.sort(key=lambda item: rank.get(item.path.name, len(LONG_FILES)))  # stable: in-file order kept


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


#: Settled beds that the tests outside ``slow`` use, named by their cache keys as the package's
#: own shipped beds are (``python/grains/testbed/beds``): each module's fresh cache starts with a
#: copy of them, so that a test run does not pour and settle them again (a third of a CI run
#: on a 2-core machine). A change of the physics or of a test's bed gives other keys, so a stale
#: file is never read: that test settles its bed again (slower, the same result), and
#: ``./dev test-beds`` stores the new set. ``tests/test_testbed_shipped.py`` checks one of them
#: against the settling code bit for bit.
TEST_BEDS_DIR = Path(__file__).parent / "beds"

#: Set by ``./dev test-beds``: each module's cache is stored back into :data:`TEST_BEDS_DIR`
#: (compressed) when the module ends.
RECORD_TEST_BEDS_ENV = "GRAINS_RECORD_TEST_BEDS"


@pytest.fixture(scope="module")
def isolated_bed_cache(tmp_path_factory):
    """Points the test bed's cache of settled beds at a fresh folder for one test module, which
    starts with a copy of the stored test beds (:data:`TEST_BEDS_DIR`)."""
    root = tmp_path_factory.mktemp("grains-cache")
    cache = root / "testbed"
    cache.mkdir()
    for f in TEST_BEDS_DIR.glob("bed-*.npz"):
        shutil.copyfile(f, cache / f.name)  # a copy: some tests damage cache files on purpose
    mp = pytest.MonkeyPatch()
    mp.setenv("GRAINS_CACHE_DIR", str(root))
    yield
    mp.undo()
    if os.environ.get(RECORD_TEST_BEDS_ENV):
        for f in cache.glob("bed-*.npz"):
            if not (TEST_BEDS_DIR / f.name).exists():
                store_compressed(f, TEST_BEDS_DIR / f.name)


def store_compressed(src: Path, dst: Path) -> None:
    """Writes the bed file ``src`` to ``dst`` compressed (the same arrays)."""
    from grains.testbed._bed import _write_bed_arrays

    with np.load(src, allow_pickle=False) as z:
        arrays = {k: z[k] for k in z.files}
    _write_bed_arrays(dst, arrays, compressed=True)


def stored_calibration(bed, **kwargs):
    """``grains.calibrate(bed, progress=False, **kwargs).calibration``, stored in
    :data:`TEST_BEDS_DIR` by ``./dev test-beds`` and loaded from there (a toy calibration on a
    small bed takes minutes of probing). The file is named by the bed's cache key and the
    settings, so a change of the physics or of the settings is never read from a stale file:
    it is made again. A slow test in the module that uses it re-makes it and compares."""
    import hashlib
    import json

    from grains import Calibration, calibrate

    blob = json.dumps({"bed": bed._key(), "kwargs": kwargs}, sort_keys=True, default=list)
    path = TEST_BEDS_DIR / f"cal-{hashlib.sha256(blob.encode()).hexdigest()[:24]}.toml"
    if path.exists():
        return Calibration.load(path, material=bed.material.name)
    cal = calibrate(bed, progress=False, **kwargs).calibration
    if os.environ.get(RECORD_TEST_BEDS_ENV):
        cal.save(path)
    return cal


def capture_figures(monkeypatch) -> dict[str, object]:
    """Every matplotlib Figure saved while ``monkeypatch`` holds, by file name: the package's
    plots write PNGs and return paths, so a test reads what a figure shows from the Figure
    itself (its axes' lines) rather than from the size of the file. The files are still
    written."""
    from pathlib import Path

    figure = pytest.importorskip("matplotlib.figure")
    saved: dict[str, object] = {}
    savefig = figure.Figure.savefig

    def capture(fig, fname, *args, **kwargs):
        saved[Path(fname).name] = fig
        return savefig(fig, fname, *args, **kwargs)

    monkeypatch.setattr(figure.Figure, "savefig", capture)
    return saved


@pytest.fixture
def saved_figures(monkeypatch):
    """The figures saved during a test (:func:`capture_figures`)."""
    return capture_figures(monkeypatch)


def vertical_lines(ax, label: str) -> list[float]:
    """The x positions of the vertical lines (``axvline``) labelled ``label`` on ``ax``."""
    xs = []
    for line in ax.get_lines():
        x = np.asarray(line.get_xdata(), dtype=float)
        if line.get_label() == label and len(x) == 2 and x[0] == x[1]:
            xs.append(float(x[0]))
    return xs


def line_labelled(ax, label: str):
    """The one line labelled ``label`` on ``ax``."""
    found = [line for line in ax.get_lines() if line.get_label() == label]
    assert len(found) == 1, f"{len(found)} lines labelled {label!r} on {ax.get_title()!r}"
    return found[0]
