"""The threads the test bed steps on (Rapier's parallel pipeline); the bottom layer, so that the
calibration's and the study's worker pools can give each worker its share.

The physics is the same, bit for bit, on any number of threads (the Rust determinism test and
``tests/test_testbed_threads.py`` run one bed on one and on two), so the number is a speed
setting, never part of a bed. What two threads gain is measured in the README (*The simulated
test bed*).
"""

from __future__ import annotations

import os

from grains import _grains
from grains._errors import InvalidInputError

__all__ = ["THREADS_ENV", "MAX_THREADS", "set_threads", "threads", "share_of_cores"]

#: The environment variable read when :mod:`grains.testbed` is imported: the threads each bed
#: of the process steps on (a calibration's and a study's worker processes get their share).
THREADS_ENV = "GRAINS_TESTBED_THREADS"
#: The most threads :func:`set_threads` accepts.
MAX_THREADS = 256


def _checked(n: object, where: str) -> int:
    wrong = f"{where} must be a whole number of threads, 1 to {MAX_THREADS}, got {n!r}"
    if isinstance(n, str):
        try:
            n = int(n.strip())
        except ValueError:
            raise InvalidInputError(wrong) from None
    if isinstance(n, bool) or not hasattr(n, "__index__"):
        raise InvalidInputError(wrong)
    k = int(n.__index__())  # type: ignore[attr-defined]
    if not 1 <= k <= MAX_THREADS:
        raise InvalidInputError(f"{where} must be 1 to {MAX_THREADS} threads, got {k}")
    return k


def set_threads(n: int) -> None:
    """Sets the threads every bed of this process steps on from now on (1 to 256; default every
    core the process may use, or :data:`THREADS_ENV`). Where several processes probe at once,
    give each its share (:func:`share_of_cores`): more threads than cores slow every one. Without
    the test bed in the extension there is nothing to set, and the number is only checked."""
    k = _checked(n, "threads")
    if hasattr(_grains, "testbed_set_threads"):
        _grains.testbed_set_threads(k)


def threads() -> int:
    """The threads the next bed steps on (1 without the test bed in the extension)."""
    return int(_grains.testbed_threads()) if hasattr(_grains, "testbed_threads") else 1


def share_of_cores(processes: int) -> int:
    """Threads for each of ``processes`` processes that step beds at once: the cores this
    process may use divided among them, at least 1."""
    try:
        cores = len(os.sched_getaffinity(0))
    except (AttributeError, OSError):  # not Linux
        cores = os.cpu_count() or 1
    return max(1, cores // max(1, int(processes)))


def _from_environment() -> None:
    value = os.environ.get(THREADS_ENV)
    if value is not None and value.strip():
        set_threads(_checked(value, THREADS_ENV))
