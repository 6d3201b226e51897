"""The results page (``docs/results.md``): its tables are made from a study's summary
(``summary.json``) by :func:`fill_results_page`; ``grains results-page PAGE`` updates them and
``tests/test_docs.py`` fails when they are out of date."""

from __future__ import annotations

import re
from collections.abc import Callable, Sequence
from typing import Any

from grains._errors import InvalidInputError
from grains.experiments import paper
from grains.experiments.summary import (
    detection_markdown,
    groups_markdown,
    operating_markdown,
    roc_markdown,
    statistics_markdown,
)

__all__ = ["RESULTS_TABLES", "fill_results_page"]


def _calibration_table(doc: dict[str, Any]) -> str:
    lines = ["| material | MV_i | T_i | RMSE | max z | paper (sand): RMSE, max z |", "|---|---|---|---|---|---|"]
    for m, c in doc["calibrations"].items():
        for row in c["sweep"]:
            b = "**" if row["best"] else ""
            ref = paper.SAND_TABLE1.get(round(row["speed_fraction"], 1)) if m == "sand" else None
            p = "" if ref is None else f"{ref[0]:.4f}, {ref[1]:.1f}"
            lines.append(
                f"| {m} | {b}{row['speed_fraction']:g}{b} | {row['period_samples']:.0f} | {b}{row['rmse']:.3f}{b} "
                f"| {row['max_z']:.2f} | {p} |"
            )
    return "\n".join(lines)


def _paper_table(doc: dict[str, Any]) -> str:
    lines = [
        "| material | D = {MV*, T*, z̄} here | median ζ here | median ζ, paper | collisions here | false alarms here |",
        "|---|---|---|---|---|---|",
    ]
    for m, c in doc["calibrations"].items():
        d = c["calibration"]
        g = doc["groups"].get(m)
        if g is None:
            continue
        med = "–" if g["zeta_median_m"] is None else f"{100 * g['zeta_median_m']:.1f} cm"
        fa = f"{g['false_alarms']}/{g['empty_runs']}" if g["empty_runs"] else "–"
        lines.append(
            f"| {m} | {{{d['speed_fraction']:g}, {d['period_samples']:.0f}, {d['threshold']:.2f}}} | {med} "
            f"| ≈ {paper.MEDIAN_ZETA_CM.get(m, float('nan')):g} cm | {g['collisions']}/{g['trials']} | {fa} |"
        )
    return "\n".join(lines)


def _sweep_table(doc: dict[str, Any], factors: Sequence[float] = (1.0, 1.2, 1.5, 2.0)) -> str:
    head = " | ".join(f"× {f:g}" for f in factors)
    lines = [f"| group (ζ median / collisions / false alarms) | {head} |", "|---" * (len(factors) + 1) + "|"]
    for k, rows in doc["threshold_sweep"].items():
        cells = []
        for f in factors:
            row = next((r for r in rows if abs(r["factor"] - f) < 1e-9), None)
            if row is None:
                cells.append("–")
                continue
            med = "–" if row["zeta_median_m"] is None else f"{100 * row['zeta_median_m']:.1f} cm"
            fa = f"{row['false_alarms']}/{row['empty_runs']}" if row["empty_runs"] else "–"
            cells.append(f"{med} / {row['collisions']}/{row['trials']} / {fa}")
        lines.append(f"| {k.replace('@', ' ')} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


RESULTS_TABLES: dict[str, Callable[[dict[str, Any]], str]] = {
    "groups": lambda doc: groups_markdown(doc["groups"]),
    "paper": _paper_table,
    "calibration": _calibration_table,
    "sweep": _sweep_table,
    "detection": detection_markdown,
    "statistics": statistics_markdown,
    "roc": roc_markdown,
    "operating": operating_markdown,
}


def fill_results_page(text: str, doc: dict[str, Any]) -> str:
    """``text`` (Markdown) with each region between ``<!-- table:NAME -->`` and
    ``<!-- /table -->`` replaced by that table made from ``doc`` (a study's summary.json):
    ``groups``, ``paper``, ``calibration``, ``sweep``. A page is up to date when this returns
    it unchanged."""

    def repl(m: re.Match[str]) -> str:
        name = m.group(1)
        if name not in RESULTS_TABLES:
            raise InvalidInputError(f"unknown table {name!r}; known: {', '.join(RESULTS_TABLES)}")
        return f"<!-- table:{name} -->\n{RESULTS_TABLES[name](doc)}\n<!-- /table -->"

    return re.sub(r"<!-- table:(\w+) -->\n.*?<!-- /table -->", repl, text, flags=re.S)
