"""Reading the force logs labs already have: ROS bags, ur_rtde recordings, CSVs with other
column names, and standard input.

* ROS 1 (``.bag``), ROS 2 (a bag folder, ``.db3``) and MCAP (``.mcap``) bags of
  ``geometry_msgs/msg/WrenchStamped`` through ``rosbags`` (extra ``ros``:
  ``pip install 'grains[ros]'``). The topic defaults to the UR ROS 2 driver's
  ``/force_torque_sensor_broadcaster/wrench``; a bag with several wrench topics and none of
  them chosen is an error that lists them. Times are the messages' header stamps (or, with
  ``stamps="receive"``, when the recorder received them; header stamps that are all zero
  fall back to those).
* ``ur_rtde`` recordings (``RTDEReceiveInterface.startFileRecording``): columns
  ``timestamp, actual_TCP_force_0..5``.
* GRAINS CSVs (``t_s, fx_n, fy_n``) and CSVs with other names through a column mapping
  (``{"t_s": "time", "fx_n": "Fx", "fy_n": "Fy"}``, or the text ``t_s=time,fx_n=Fx,fy_n=Fy``).
* ``-`` reads a CSV from standard input.

Every reader returns a :class:`ForceRecord`; every bad input raises :class:`LogFormatError`
(a :class:`grains.InvalidInputError`).
"""

from __future__ import annotations

import csv
import io
import math
import os
import sys
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TextIO

import numpy as np

from grains._errors import InvalidInputError

__all__ = [
    "DEFAULT_WRENCH_TOPIC",
    "ForceRecord",
    "LogFormatError",
    "parse_columns",
    "read_bag",
    "read_csv",
    "read_force",
    "wrench_topics",
]

#: The wrench topic of the Universal Robots ROS 2 driver.
DEFAULT_WRENCH_TOPIC = "/force_torque_sensor_broadcaster/wrench"
WRENCH_TYPES = ("geometry_msgs/msg/WrenchStamped", "geometry_msgs/WrenchStamped")
BAG_SUFFIXES = (".bag", ".db3", ".mcap")
STANDARD = {"t_s": "t_s", "fx_n": "fx_n", "fy_n": "fy_n"}
UR_RTDE = {"t_s": "timestamp", "fx_n": "actual_TCP_force_0", "fy_n": "actual_TCP_force_1"}


class LogFormatError(InvalidInputError):
    """A log that cannot be read: unknown format, missing columns or topic, bad numbers."""


@dataclass
class ForceRecord:
    """A recorded force stream: ``t_s`` (N,) s (a bag's from its first message; a CSV's as
    written), ``force_xy`` (N, 2) N,
    ``wrench`` (N, 6) (forces N, torques N·m; NaN where the source has none), the material
    if the log names one, and what it was read from."""

    t_s: np.ndarray
    force_xy: np.ndarray
    wrench: np.ndarray
    material: str | None = None
    source: str = ""
    meta: dict[str, Any] = field(default_factory=dict)

    def __len__(self) -> int:
        return len(self.t_s)


def _record(t: Any, wrench: Any, material: str | None, source: str, **meta: Any) -> ForceRecord:
    t = np.asarray(t, dtype=np.float64)
    w = np.asarray(wrench, dtype=np.float64)
    if len(t) == 0:
        raise LogFormatError(f"{source}: no samples")
    return ForceRecord(t_s=t, force_xy=w[:, :2].copy(), wrench=w, material=material, source=source, meta=meta)


# -- bags -------------------------------------------------------------------------------------


def _rosbags() -> Any:
    from grains.rig._base import require_extra

    return require_extra("rosbags.highlevel", "ros", "reading ROS bags")


def _open_bag(path: str | os.PathLike[str]) -> Any:
    hl = _rosbags()
    from rosbags.typesys import Stores, get_typestore

    p = Path(path)
    if not p.exists():
        raise LogFormatError(f"{p}: no such bag")
    try:
        return hl.AnyReader([p], default_typestore=get_typestore(Stores.ROS2_HUMBLE))
    except Exception as e:  # rosbags' reader errors have no common public base
        raise LogFormatError(f"{p}: not a readable ROS bag ({e})") from None


def wrench_topics(path: str | os.PathLike[str]) -> dict[str, int]:
    """The bag's ``WrenchStamped`` topics and their message counts."""
    reader = _open_bag(path)
    try:
        with reader:
            out: dict[str, int] = {}
            for c in reader.connections:
                if c.msgtype in WRENCH_TYPES:
                    out[c.topic] = out.get(c.topic, 0) + int(c.msgcount)
            return out
    except LogFormatError:
        raise
    except Exception as e:
        raise LogFormatError(f"{path}: not a readable ROS bag ({e})") from None


def read_bag(path: str | os.PathLike[str], topic: str | None = None, *, stamps: str = "header") -> ForceRecord:
    """The wrench stream of one topic of a ROS 1, ROS 2 or MCAP bag (see the module docs)."""
    if stamps not in ("header", "receive"):
        raise LogFormatError(f"stamps must be 'header' or 'receive', got {stamps!r}")
    reader = _open_bag(path)
    try:
        with reader:
            all_topics = {c.topic: c.msgtype for c in reader.connections}
            wrench = sorted({c.topic for c in reader.connections if c.msgtype in WRENCH_TYPES})
            if topic is None:
                if DEFAULT_WRENCH_TOPIC in wrench:
                    topic = DEFAULT_WRENCH_TOPIC
                elif len(wrench) == 1:
                    topic = wrench[0]
                elif not wrench:
                    raise LogFormatError(
                        f"{path}: no geometry_msgs/msg/WrenchStamped topic; its topics: "
                        + ", ".join(f"{t} ({m})" for t, m in sorted(all_topics.items()))
                    )
                else:
                    raise LogFormatError(
                        f"{path} has {len(wrench)} wrench topics; choose one with --topic: " + ", ".join(wrench)
                    )
            if topic not in all_topics:
                raise LogFormatError(f"{path}: no topic {topic!r}; its wrench topics: {', '.join(wrench) or 'none'}")
            if all_topics[topic] not in WRENCH_TYPES:
                raise LogFormatError(f"{path}: topic {topic!r} is {all_topics[topic]}, not a WrenchStamped")
            conns = [c for c in reader.connections if c.topic == topic]
            t_head, t_recv, rows = [], [], []
            for conn, t_ns, raw in reader.messages(connections=conns):
                m: Any = reader.deserialize(raw, conn.msgtype)
                st = m.header.stamp
                t_head.append(int(st.sec) + 1e-9 * int(st.nanosec))
                t_recv.append(1e-9 * int(t_ns))
                f, tq = m.wrench.force, m.wrench.torque
                rows.append((f.x, f.y, f.z, tq.x, tq.y, tq.z))
    except LogFormatError:
        raise
    except Exception as e:
        raise LogFormatError(f"{path}: cannot read topic {topic!r} ({e})") from None
    if not rows:
        raise LogFormatError(f"{path}: topic {topic!r} has no messages")
    used = stamps
    if stamps == "header" and not any(t_head):
        used = "receive"
    t = np.asarray(t_head if used == "header" else t_recv)
    order = np.argsort(t, kind="stable")  # a recorder may store out of order; the stream is by time
    return _record(
        t[order] - t.min(),
        np.asarray(rows)[order],
        None,
        f"{path}:{topic}",
        topic=topic,
        stamps=used,
        t0_s=float(t.min()),
    )


# -- CSV --------------------------------------------------------------------------------------


def parse_columns(text: str | Mapping[str, str] | None) -> dict[str, str] | None:
    """A column mapping from ``t_s=time,fx_n=Fx,fy_n=Fy`` (or a mapping); None stays None."""
    if text is None:
        return None
    if isinstance(text, Mapping):
        items = dict(text)
    else:
        items = {}
        for part in text.split(","):
            key, sep, col = part.partition("=")
            if not sep or not key.strip() or not col.strip():
                raise LogFormatError(f"a column mapping is t_s=NAME,fx_n=NAME,fy_n=NAME; got {text!r}")
            items[key.strip()] = col.strip()
    unknown = sorted(set(items) - set(STANDARD))
    if unknown:
        raise LogFormatError(f"unknown key(s) {', '.join(unknown)} in the column mapping; use t_s, fx_n, fy_n")
    return {**STANDARD, **items}


def _read_rows(fh: TextIO, where: str) -> tuple[list[str], list[list[str]], str | None]:
    material = None
    lines = []
    try:
        for line in fh:
            s = line.lstrip()
            if s.startswith("#"):
                body = s[1:].strip()
                if body.lower().startswith("material:"):
                    material = body.split(":", 1)[1].strip() or None
                continue
            if s.strip():
                lines.append(line)
    except UnicodeDecodeError:
        raise LogFormatError(f"{where}: not a text CSV file") from None
    rows = list(csv.reader(lines, skipinitialspace=True))
    if not rows:
        raise LogFormatError(f"{where}: empty CSV (expected a header row)")
    if len(rows[0]) == 1 and " " in rows[0][0]:  # ur_rtde writes commas; some tools write spaces
        rows = [r[0].split() for r in rows]
    return [h.strip() for h in rows[0]], rows[1:], material


def read_csv(source: str | os.PathLike[str] | TextIO, columns: Any = None) -> ForceRecord:
    """A force CSV: GRAINS' own columns, an ``ur_rtde`` recording (recognised by its header),
    or any CSV with ``columns`` mapping t_s/fx_n/fy_n to its names. ``source`` may be ``-``
    (standard input) or an open text file."""
    if isinstance(source, str) and source == "-":
        fh, where, close = sys.stdin, "<stdin>", False
    elif isinstance(source, io.IOBase) or hasattr(source, "read"):
        fh, where, close = source, getattr(source, "name", "<stream>"), False  # type: ignore[assignment]
    else:
        p = Path(source)  # type: ignore[arg-type]
        if not p.exists():
            raise LogFormatError(f"{p}: no such file")
        fh, where, close = p.open(newline="", encoding="utf-8"), str(p), True  # noqa: SIM115
    try:
        header, rows, material = _read_rows(fh, where)  # type: ignore[arg-type]
    finally:
        if close:
            fh.close()
    mapping = parse_columns(columns)
    kind = "mapped"
    if mapping is None:
        if all(c in header for c in STANDARD.values()):
            mapping, kind = dict(STANDARD), "grains"
        elif all(c in header for c in UR_RTDE.values()):
            mapping, kind = dict(UR_RTDE), "ur_rtde"
        else:
            raise LogFormatError(
                f"{where}: columns t_s, fx_n, fy_n not found (nor an ur_rtde recording's timestamp, "
                f"actual_TCP_force_0..5); its header is {header}. Map yours with --columns t_s=NAME,fx_n=NAME,fy_n=NAME"
            )
    missing = [c for c in mapping.values() if c not in header]
    if missing:
        raise LogFormatError(f"{where}: missing column(s) {', '.join(missing)}; the header is {header}")
    idx = [header.index(mapping[k]) for k in ("t_s", "fx_n", "fy_n")]
    extra = [f"actual_TCP_force_{i}" for i in range(2, 6)] if kind == "ur_rtde" else []
    extra_idx = [header.index(c) for c in extra if c in header]
    data = np.full((len(rows), 7), np.nan)
    for r, row in enumerate(rows):
        try:
            vals = [float(row[i]) for i in idx]
            data[r, :3] = vals
            for j, i in enumerate(extra_idx):
                data[r, 3 + j] = float(row[i])
        except (ValueError, IndexError):
            raise LogFormatError(f"{where}: data row {r + 1} is not numbers in the mapped columns: {row}") from None
        if not all(math.isfinite(v) for v in vals):
            raise LogFormatError(f"{where}: data row {r + 1} has a NaN or Inf: {row}")
    if len(data) == 0:
        raise LogFormatError(f"{where}: no samples after the header")
    return _record(data[:, 0], data[:, 1:], material, where, format=kind)


def is_bag(path: str | os.PathLike[str]) -> bool:
    p = Path(path)
    return p.suffix in BAG_SUFFIXES or (p.is_dir() and (p / "metadata.yaml").exists())


def read_force(
    source: str | os.PathLike[str],
    *,
    topic: str | None = None,
    columns: Any = None,
    stamps: str = "header",
) -> ForceRecord:
    """Any recorded force log: a bag (by suffix or a bag folder), a saved ProbeLog ``.npz``,
    a CSV (see :func:`read_csv`), or ``-`` for a CSV on standard input."""
    if str(source) == "-":
        return read_csv("-", columns)
    p = Path(source)
    if is_bag(p):
        return read_bag(p, topic, stamps=stamps)
    if topic is not None:
        raise LogFormatError(f"{p}: --topic is for ROS bags (.bag, .db3, .mcap or a bag folder)")
    if not p.exists():
        raise LogFormatError(f"{p}: no such file")
    if p.suffix == ".npz":
        from grains.replay import read_force_log

        t, f, material = read_force_log(p)
        w = np.column_stack([f, np.full((len(f), 4), np.nan)])
        return _record(t, w, material, str(p), format="probelog")
    return read_csv(p, columns)
