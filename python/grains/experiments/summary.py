"""A study's numbers: per group (material, MV, detector) the sensing ranges, collisions and
false alarms; the same runs at other thresholds; the fixed-force baselines; the summary file
(``summary.json``) the results page is made from."""

from __future__ import annotations

import json
import os
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from grains import stats
from grains._errors import InvalidInputError
from grains._version import __version__
from grains.calibration import Calibration
from grains.experiments.spec import DETECTION_DISTANCES_M, Z_LEVELS, Outcome, Record, TrialResult, TrialSpec
from grains.experiments.trial import outcome_at

__all__ = [
    "DEFAULT_STOP_LATENCY_S",
    "DEFAULT_STOP_DECELERATION_M_S2",
    "STOP_LATENCIES_S",
    "collided_after_stop",
    "DETECTION_DISTANCES_M",
    "detection_curve",
    "detection_markdown",
    "format_groups",
    "group_key",
    "groups_markdown",
    "load_results",
    "operating_curve",
    "operating_markdown",
    "roc_by_distance",
    "roc_markdown",
    "statistics_markdown",
    "study_statistics",
    "summarize",
    "threshold_sweep",
    "tuned_force_threshold",
    "write_summary",
]


#: The arm's stop latency, s: from the force sample that alarms to the arm starting to
#: brake. The sample reaches the loop up to one period late (16 ms at 62.5 Hz; the FT 300
#: streams at 100 Hz and is resampled), the loop's decision and the RTDE command take a
#: controller cycle or two (2-8 ms at 500/125 Hz), and the controller reacts in its next
#: cycle: about 30-40 ms, rounded up to 50 ms.
DEFAULT_STOP_LATENCY_S = 0.05
#: The deceleration of the stop, m/s²: ``grains.rig.URArm``'s ``servoStop``/``stopL`` default
#: (2 m/s²). At MV 0.7 of the spiral (0.063 m/s) it brakes over 1.0 mm in 32 ms.
DEFAULT_STOP_DECELERATION_M_S2 = 2.0
#: The latencies the results page reports collisions at, s.
STOP_LATENCIES_S = (0.0, 0.1, 0.2, 0.5)
_PAPER_MAX_SPEED_M_S = 0.08968  # Vmax of eq:T_equation, the spiral's speed at MV = 1


def collided_after_stop(
    result: TrialResult,
    outcome: Outcome | None = None,
    *,
    latency_s: float = DEFAULT_STOP_LATENCY_S,
    deceleration_m_s2: float = DEFAULT_STOP_DECELERATION_M_S2,
    max_speed_m_s: float = _PAPER_MAX_SPEED_M_S,
) -> bool:
    """Whether the probe reaches the object although the detector alarmed, once the arm's stop
    takes time: after the alarm the probe goes on along its path for ``latency_s``, then
    brakes from the spiral's speed v = MV · ``max_speed_m_s`` at ``deceleration_m_s2``, over
    v²/2a. The trial's run went on past the alarm, so its contact sample says where along
    the path the object is: a collision if contact comes within ``latency_s · fs + v fs / 2a``
    samples of the stop (or there was no stop). ``outcome`` is the run at another threshold
    (:func:`outcome_at`); default the trial's own. Empty runs never collide."""
    for name, v in (("latency_s", latency_s), ("deceleration_m_s2", deceleration_m_s2)):
        if not (isinstance(v, int | float) and np.isfinite(v) and v >= 0):
            raise InvalidInputError(f"{name} must be >= 0, got {v!r}")
    if deceleration_m_s2 == 0:
        raise InvalidInputError("deceleration_m_s2 must be > 0")
    stop = result.stop_index if outcome is None else outcome.stop_index
    contact = result.contact_index
    if result.empty or contact is None:
        return False
    if stop is None or contact <= stop:
        return True
    v = result.speed_fraction * max_speed_m_s
    fs = result.sample_rate_hz
    return contact <= stop + latency_s * fs + v * fs / (2 * deceleration_m_s2)


def group_key(r: TrialResult) -> str:
    """The group a result belongs to: its material, ``@MV<mv>`` at a non-optimal speed, and
    ``@force<F>N-own-run`` for a fixed-force run of its own."""
    key = r.spec.material + ("" if r.spec.speed_fraction is None else f"@MV{r.speed_fraction:g}")
    if r.spec.detector == "force":
        key += f"@force{r.spec.force_threshold_n:g}N-own-run"
    return key


def load_results(doc: dict[str, Any]) -> list[TrialResult]:
    """The trials of a study's summary (``summary.json``) as results."""
    return [TrialResult.from_json(d) for d in doc["trials"]]


def _group(material: str, speed_fraction: float, threshold: float, detector: str) -> dict[str, Any]:
    return {
        "material": material,
        "speed_fraction": speed_fraction,
        "threshold": threshold,
        "detector": detector,
        "zeta_m": [],
        "stop_t_s": [],
        "trials": 0,
        "collisions": 0,
        "no_stop": 0,
        "empty_runs": 0,
        "false_alarms": 0,
        "empty_scored_s": 0.0,
        "empty_alarm_episodes": 0,
        "collisions_at_latency": {f"{t:g}": 0 for t in STOP_LATENCIES_S},
        "collisions_default_stop": 0,
    }


def summarize(
    results: Iterable[TrialResult],
    *,
    force_thresholds: Sequence[float] = (),
    baseline_materials: Sequence[str] = ("sand",),
) -> dict[str, dict[str, Any]]:
    """Per material (and speed fraction): ζ of every object trial, collisions (the probe
    reached the cylinder before any alarm), runs without a stop, and false alarms in the empty
    runs. With ``force_thresholds`` (N), also the fixed-force baseline on the same runs in
    ``baseline_materials``: groups ``"<material>@force<F>N"``."""
    results = list(results)
    groups: dict[str, dict[str, Any]] = {}
    force_thresholds = list(dict.fromkeys(float(f"{float(f):g}") for f in force_thresholds))  # one group each

    def add(g: dict[str, Any], r: TrialResult, o: Outcome) -> None:
        if r.empty:
            g["empty_runs"] += 1
            g["false_alarms"] += int(o.alarm)
            g["empty_scored_s"] += r.scored_s
            if g["detector"] == "grains":
                g["empty_alarm_episodes"] += r.alarm_episodes
            return
        g["trials"] += 1
        g["collisions"] += int(o.collided)
        for t in STOP_LATENCIES_S:
            g["collisions_at_latency"][f"{t:g}"] += int(collided_after_stop(r, o, latency_s=t))
        g["collisions_default_stop"] += int(collided_after_stop(r, o))
        if o.sensing_range_m is not None:
            assert o.stop_index is not None
            g["zeta_m"].append(o.sensing_range_m)
            g["stop_t_s"].append(o.stop_index / r.sample_rate_hz)
        elif not o.collided:
            g["no_stop"] += 1

    for r in results:
        spec = r.spec
        g = groups.setdefault(group_key(r), _group(spec.material, r.speed_fraction, r.threshold, spec.detector))
        stored = Outcome(
            stop_index=r.stop_index,
            sensing_range_m=r.sensing_range_m,
            collided=r.collided,
            alarm=r.stop_index is not None,
        )
        add(g, r, stored)
        at_mv_star = spec.detector == "grains" and spec.speed_fraction is None
        if at_mv_star and spec.material in baseline_materials:
            for f in force_thresholds:
                k = f"{spec.material}@force{f:g}N"
                gf = groups.setdefault(k, _group(spec.material, r.speed_fraction, float(f), "force"))
                add(gf, r, outcome_at(r, f, signal="force"))
    for g in groups.values():
        z = np.asarray(g["zeta_m"])
        g["zeta_median_m"] = float(np.median(z)) if len(z) else None
        g.update(_intervals(g))
    return groups


def _interval(iv: stats.Interval) -> list[float]:
    return [iv.estimate, iv.low, iv.high]


def _intervals(g: dict[str, Any]) -> dict[str, Any]:
    """A group's rates with 95 % intervals, as ``[estimate, low, high]``: false alarms per hour
    of scored probing (alarm episodes, Garwood's exact Poisson interval), the per-run
    false-alarm probability and the collision rate (Clopper–Pearson)."""
    out: dict[str, Any] = {"false_alarms_per_hour": None, "false_alarm_run_rate": None, "collision_rate": None}
    hours = g["empty_scored_s"] / 3600
    if g["detector"] == "grains" and hours > 0:
        out["false_alarms_per_hour"] = _interval(stats.poisson_rate_interval(g["empty_alarm_episodes"], hours))
    if g["empty_runs"]:
        out["false_alarm_run_rate"] = _interval(stats.clopper_pearson(g["false_alarms"], g["empty_runs"]))
    if g["trials"]:
        out["collision_rate"] = _interval(stats.clopper_pearson(g["collisions"], g["trials"]))
    return out


def tuned_force_threshold(results: Iterable[TrialResult], material: str) -> float | None:
    """The fixed force threshold tuned on ``material``: 1.1 × the largest force of its empty
    runs (the smallest threshold with a margin that raises no alarm in them); None without
    empty runs there."""
    forces = [r.max_force_n for r in results if r.spec.material == material and r.empty]
    return round(1.1 * max(forces), 3) if forces else None


def threshold_sweep(
    results: Iterable[TrialResult], factors: Sequence[float] = tuple(np.round(np.arange(0.8, 2.01, 0.1), 2))
) -> dict[str, list[dict[str, Any]]]:
    """The GRAINS trials of each group (material, MV) again at thresholds ``factor × z̄``, from
    the same runs (:func:`outcome_at`): per factor the median and quartiles of ζ, collisions,
    runs without a stop and false alarms in the empty runs."""
    by: dict[str, list[TrialResult]] = {}
    for r in results:
        if r.spec.detector == "grains":
            by.setdefault(group_key(r), []).append(r)
    out: dict[str, list[dict[str, Any]]] = {}
    for key, rs in by.items():
        rows = []
        for f in factors:
            zeta, coll, nostop, fa, ne = [], 0, 0, 0, 0
            for r in rs:
                o = outcome_at(r, float(f) * r.threshold)
                if r.empty:
                    ne += 1
                    fa += int(o.alarm)
                elif o.sensing_range_m is not None:
                    zeta.append(o.sensing_range_m)
                elif o.collided:
                    coll += 1
                else:
                    nostop += 1
            q = np.percentile(zeta, [25, 50, 75]).tolist() if zeta else [None, None, None]
            rows.append(
                {
                    "factor": float(f),
                    "threshold": float(f) * rs[0].threshold,
                    "trials": sum(1 for r in rs if not r.empty),
                    "zeta_q25_m": q[0],
                    "zeta_median_m": q[1],
                    "zeta_q75_m": q[2],
                    "collisions": coll,
                    "no_stop": nostop,
                    "empty_runs": ne,
                    "false_alarms": fa,
                }
            )
        out[key] = rows
    return out


def write_summary(
    results: list[TrialResult],
    calibrations: dict[str, Calibration],
    path: str | os.PathLike[str],
    *,
    force_thresholds: Sequence[float] = (),
    extra: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """Writes the numbers of a study as JSON: per material the calibration (D and the sweep),
    the ζ of every trial, collisions and false alarms (and the force baselines at
    ``force_thresholds``); ``extra`` is stored as it is."""
    groups = summarize(results, force_thresholds=force_thresholds)
    doc = {
        "software_version": __version__,
        "calibrations": {m: c._content() for m, c in calibrations.items()},
        "force_thresholds_n": [float(f) for f in force_thresholds],
        **(extra or {}),
        "groups": groups,
        "threshold_sweep": threshold_sweep(results),
        "detection": detection_curve(results),
        "statistics": study_statistics(results),
        "roc": roc_by_distance(results),
        "operating_curve": operating_curve(results),
        "trials": [r.to_json() for r in results],
    }
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    p.write_text(json.dumps(doc, indent=1))
    return doc


def format_groups(groups: dict[str, dict[str, Any]]) -> str:
    """The study's table as text."""
    lines = [f"{'group':<28} {'z̄':>6} {'trials':>6} {'median ζ':>9} {'collided':>8} {'no stop':>7} {'false al.':>9}"]
    for k, g in groups.items():
        med = "-" if g["zeta_median_m"] is None else f"{100 * g['zeta_median_m']:.1f} cm"
        fa = f"{g['false_alarms']}/{g['empty_runs']}" if g["empty_runs"] else "-"
        lines.append(
            f"{k:<28} {g['threshold']:>6.2f} {g['trials']:>6} {med:>9} {g['collisions']:>8} {g['no_stop']:>7} {fa:>9}"
        )
    return "\n".join(lines)


def groups_markdown(groups: dict[str, dict[str, Any]]) -> str:
    """The study's table as Markdown (for the results page): per group the threshold (z̄, or
    N for the force baselines), trials, ζ (median and quartiles), collisions, runs without a
    stop, the median time of the stops, and false alarms in the empty runs (runs with one, and
    separate crossings of z̄ per hour of scored probing)."""
    lines = [
        "| group | threshold | trials | ζ median (quartiles) | collisions (95 % CI) | collisions at 0 / 0.1 / 0.2 / "
        "0.5 s stop latency | no stop | stop time, median | false alarms (empty runs, 95 % CI) | "
        "crossings of z̄ per hour (empty runs, 95 % CI) |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]

    def ci(v: list[float] | None, scale: float = 1.0, fmt: str = ".0f") -> str:
        return "" if v is None else f" ({scale * v[1]:{fmt}}–{scale * v[2]:{fmt}})"

    for k, g in groups.items():
        z = np.asarray(g["zeta_m"]) * 100
        zeta = "–" if not len(z) else f"{np.median(z):.1f} cm ({np.percentile(z, 25):.1f}–{np.percentile(z, 75):.1f})"
        thr = f"{g['threshold']:g} N" if g["detector"] == "force" else f"z̄ = {g['threshold']:.2f}"
        st = f"{np.median(g['stop_t_s']):.1f} s" if g["stop_t_s"] else "–"
        if g["empty_runs"]:
            fa = (
                f"{g['false_alarms']}/{g['empty_runs']}"
                + ci(g.get("false_alarm_run_rate"), 100, ".0f")
                + (" %" if g.get("false_alarm_run_rate") else "")
            )
            fah = g.get("false_alarms_per_hour")
            rate = "–" if fah is None else f"{fah[0]:.0f}" + ci(fah)
        else:
            fa = rate = "–"
        coll = f"{g['collisions']}" + ci(g.get("collision_rate"), 100) + (" %" if g.get("collision_rate") else "")
        lat = g.get("collisions_at_latency")
        by_lat = " / ".join(str(v) for v in lat.values()) if lat else "–"
        name = k.replace("@", " ")
        lines.append(
            f"| {name} | {thr} | {g['trials']} | {zeta} | {coll} | {by_lat} | {g['no_stop']} | {st} | {fa} | {rate} |"
        )
    return "\n".join(lines)


# ---------------------------------------------------------------------------------------------
# the study's statistics (issue 14)


def _grains_at_mv_star(results: Iterable[TrialResult]) -> dict[str, list[TrialResult]]:
    by: dict[str, list[TrialResult]] = {}
    for r in results:
        if r.spec.detector == "grains" and r.spec.speed_fraction is None:
            by.setdefault(r.spec.material, []).append(r)
    return by


def detection_curve(
    results: Iterable[TrialResult], distances_m: Sequence[float] = DETECTION_DISTANCES_M
) -> dict[str, list[dict[str, Any]]]:
    """Per material (GRAINS at MV*), for each distance d the share of object trials that
    stopped with the probe still at least d from the cylinder (the gap at the stop ≥ d), with
    its Clopper–Pearson 95 % interval, beside the false alarms per hour of the same z̄ in the
    controls. (On a spiral the gap swings by a loop's diameter; a stop is counted at the gap
    where it happened.)"""
    out: dict[str, list[dict[str, Any]]] = {}
    for m, rs in _grains_at_mv_star(results).items():
        objs = [r for r in rs if not r.empty]
        if not objs:
            continue
        groups = summarize(rs)
        fah = groups[m]["false_alarms_per_hour"] if m in groups else None
        rows = []
        for d in distances_m:
            k = sum(1 for r in objs if r.gap_at_stop_m is not None and not r.collided and r.gap_at_stop_m >= d)
            iv = stats.clopper_pearson(k, len(objs))
            rows.append(
                {"d_m": float(d), "detected": k, "trials": len(objs), "p": _interval(iv), "false_alarms_per_hour": fah}
            )
        out[m] = rows
    return out


def study_statistics(results: Iterable[TrialResult], *, n_resamples: int = 2000, seed: int = 0) -> dict[str, Any]:
    """The study's claims with their uncertainty: per material (GRAINS at MV*) the median ζ
    with a bootstrap interval over packings (whole packings resampled), the packings' intraclass
    correlation of ζ and the effective number of independent trials (Kish), the time from
    alarm to contact (median, s) and the spiral loops before contact; and the pairwise
    comparisons of ζ between materials (Mann–Whitney U, two-sided) with Holm's correction, over
    the trials and over the packings' medians (which stay valid when trials on one packing are
    correlated)."""
    from scipy import stats as _st

    from grains import _grains

    per: dict[str, dict[str, Any]] = {}
    zetas: dict[str, list[float]] = {}
    packing_medians: dict[str, list[float]] = {}
    # false alarms per hour pooled over the materials' controls (GRAINS at MV*)
    episodes, hours = 0, 0.0
    for m, rs in _grains_at_mv_star(results).items():
        for r in rs:
            if r.empty:
                episodes += r.alarm_episodes
                hours += r.scored_s / 3600
        stopped = [r for r in rs if not r.empty and r.sensing_range_m is not None]
        if not stopped:
            continue
        by_packing: dict[int, list[float]] = {}
        for r in stopped:
            by_packing.setdefault(r.spec.seed, []).append(float(r.sensing_range_m))  # type: ignore[arg-type]
        z = [v for vs in by_packing.values() for v in vs]
        zetas[m] = z
        packing_medians[m] = [float(np.median(vs)) for vs in by_packing.values()]
        entry: dict[str, Any] = {
            "trials_stopped": len(z),
            "packings": len(by_packing),
            "zeta_median_m": [float(np.median(z)), None, None],
        }
        if len(by_packing) >= 2:
            b = stats.bootstrap_groups(list(by_packing.values()), np.median, n_resamples=n_resamples, seed=seed)
            entry["zeta_median_m"] = [b.estimate, b.low, b.high]
            try:
                icc = stats.intraclass_correlation(list(by_packing.values()))
            except InvalidInputError:  # one trial per packing: no within-packing spread to compare
                icc = 0.0
            entry["icc"] = icc
            entry["effective_trials"] = stats.effective_trials([len(v) for v in by_packing.values()], icc)
        lead = [
            (r.contact_index - r.stop_index) / r.sample_rate_hz
            for r in stopped
            if r.contact_index is not None and r.stop_index is not None
        ]
        if lead:
            # the study's spiral: the calibrations' CR 2 cm and AV 1 cm
            spiral = _grains.SpiralTrajectory(
                circle_radius_m=0.02, advance_m=0.01, speed_fraction=stopped[0].speed_fraction
            )
            period_s = spiral.period_samples / spiral.sample_rate_hz
            entry["alarm_to_contact_s"] = float(np.median(lead))
            entry["loops_before_contact"] = float(np.median(lead) / period_s)
        per[m] = entry
    names = sorted(zetas)
    pairs = [(a, b) for i, a in enumerate(names) for b in names[i + 1 :] if len(zetas[a]) >= 2 and len(zetas[b]) >= 2]
    pvals = [float(_st.mannwhitneyu(zetas[a], zetas[b], alternative="two-sided").pvalue) for a, b in pairs]
    adj = stats.holm(pvals).tolist() if pvals else []
    # The same comparisons on the packings' medians: one value per packing, so independent
    # whatever the trials on one packing share (the ICC); less power, no assumption.
    pk = [
        float(_st.mannwhitneyu(packing_medians[a], packing_medians[b], alternative="two-sided").pvalue)
        if len(packing_medians[a]) >= 2 and len(packing_medians[b]) >= 2
        else None
        for a, b in pairs
    ]
    known = [p for p in pk if p is not None]
    adj_known = iter(stats.holm(known).tolist() if known else [])
    adj_pk = [None if p is None else next(adj_known) for p in pk]
    pairwise = [
        {
            "a": a,
            "b": b,
            "pvalue": p,
            "holm": q,
            "pvalue_packings": pp,
            "holm_packings": qp,
            "median_difference_m": float(np.median(zetas[a]) - np.median(zetas[b])),
        }
        for (a, b), p, q, pp, qp in zip(pairs, pvals, adj, pk, adj_pk, strict=True)
    ]
    pooled = None
    if hours > 0:
        pooled = {
            "false_alarms_per_hour": _interval(stats.poisson_rate_interval(episodes, hours)),
            "alarm_episodes": episodes,
            "control_hours": hours,
        }
    return {"materials": per, "pairwise": pairwise, "pooled": pooled}


def statistics_markdown(doc: dict[str, Any]) -> str:
    """The study's statistics (:func:`study_statistics`) as Markdown tables."""
    st = doc.get("statistics")
    if not st:
        return "(no statistics in this summary)"
    lines = [
        "| material | stopped trials (packings) | median ζ (95 % CI over packings) | ICC | effective trials | "
        "alarm to contact, median | loops before contact |",
        "|---|---|---|---|---|---|---|",
    ]
    for m, e in st["materials"].items():
        z = e["zeta_median_m"]
        ci = "" if z[1] is None else f" ({100 * z[1]:.1f}–{100 * z[2]:.1f})"
        icc = f"{e['icc']:.2f}" if "icc" in e else "–"
        eff = f"{e['effective_trials']:.1f}" if "effective_trials" in e else "–"
        lead = f"{e['alarm_to_contact_s']:.2f} s" if "alarm_to_contact_s" in e else "–"
        loops = f"{e['loops_before_contact']:.2f}" if "loops_before_contact" in e else "–"
        lines.append(
            f"| {m} | {e['trials_stopped']} ({e['packings']}) | {100 * z[0]:.1f} cm{ci} | {icc} | {eff} "
            f"| {lead} | {loops} |"
        )
    pooled = st.get("pooled")
    if pooled:
        f = pooled["false_alarms_per_hour"]
        lines += [
            "",
            f"Pooled over the materials' controls: {pooled['alarm_episodes']} false alarms in "
            f"{60 * pooled['control_hours']:.1f} min of scored probing, {f[0]:.0f} an hour "
            f"(95 %: {f[1]:.0f}–{f[2]:.0f}).",
        ]
    if st["pairwise"]:
        lines += [
            "",
            "| ζ: material against material | median difference | Mann–Whitney p | Holm-adjusted p "
            "| on the packings' medians: p | Holm-adjusted |",
            "|---|---|---|---|---|---|",
        ]

        def p2(v: float | None) -> str:
            return "–" if v is None else f"{v:.2g}"

        for c in st["pairwise"]:
            lines.append(
                f"| {c['a']} – {c['b']} | {100 * c['median_difference_m']:+.1f} cm | {c['pvalue']:.2g} "
                f"| {c['holm']:.2g} | {p2(c.get('pvalue_packings'))} | {p2(c.get('holm_packings'))} |"
            )
    return "\n".join(lines)


def detection_markdown(doc: dict[str, Any]) -> str:
    """The detection curve (:func:`detection_curve`) as a Markdown table: per material the share
    of trials stopped at a gap of at least d, with its interval."""
    curve = doc.get("detection")
    if not curve:
        return "(no detection curve in this summary)"
    ds = [row["d_m"] for row in next(iter(curve.values()))]
    lines = [
        "| material | " + " | ".join(f"d = {100 * d:g} cm" for d in ds) + " | false alarms per hour at this z̄ |",
        "|---" * (len(ds) + 2) + "|",
    ]
    for m, rows in curve.items():
        cells = [f"{100 * r['p'][0]:.0f} % ({100 * r['p'][1]:.0f}–{100 * r['p'][2]:.0f})" for r in rows]
        fah = rows[0]["false_alarms_per_hour"]
        fa = "–" if fah is None else f"{fah[0]:.0f} ({fah[1]:.0f}–{fah[2]:.0f})"
        lines.append(f"| {m} | " + " | ".join(cells) + f" | {fa} |")
    return "\n".join(lines)


# ---------------------------------------------------------------------------------------------
# the ROC against the distance, and the operating curve (issue 14)

#: The levels of z̄ the stored ROC gives (every 0.5 of :data:`Z_LEVELS`).
ROC_LEVELS = Z_LEVELS[::5]
#: The levels of z̄ the results page shows the operating curve at.
OPERATING_LEVELS_SHOWN = (2.0, 3.0, 4.0, 5.0, 6.0, 8.0, 10.0)


def _max_before(records: Sequence[Record], index: int) -> float:
    """The largest value of a stream before sample ``index``, from its running-maximum records
    (-inf: nothing scored before it)."""
    best = -np.inf
    for r in records:
        if r.index >= index:
            break
        best = r.value
    return best


def _path_key(spec: TrialSpec) -> tuple[Any, ...]:
    """What a trial and its control share: the packing, the cylinder's position, the path."""
    return (
        spec.material,
        spec.seed,
        round(spec.object_x_m, 9),
        round(spec.object_dy_m, 9),
        spec.start_gap_m,
        spec.depth_m,
        spec.speed_fraction,
        spec.detector,
        spec.bed_size_m,
        spec.fill_height_m,
    )


def _control_key(spec: TrialSpec) -> tuple[Any, ...] | None:
    """The key of the trial a control belongs to; None for a plain empty run (not sham-buried:
    its bed differs from the trial's by more than the object)."""
    return _path_key(spec) if spec.sham else None


def _auc(pos: np.ndarray, neg: np.ndarray) -> float:
    """P(a positive score > a negative one), ties one half (the Mann–Whitney U over n m)."""
    p, n = np.asarray(pos, dtype=float)[:, None], np.asarray(neg, dtype=float)[None, :]
    return float(((p > n).sum() + 0.5 * (p == n).sum()) / (p.size * n.size))


def roc_by_distance(
    results: Iterable[TrialResult],
    distances_m: Sequence[float] = DETECTION_DISTANCES_M,
    *,
    n_resamples: int = 2000,
    seed: int = 0,
) -> dict[str, list[dict[str, Any]]]:
    """How well z tells an approach to a buried object from probing a sham-buried bed, before
    the gap falls below d: per material (GRAINS at MV*) and distance d.

    Each object trial is paired with its control (the same packing, cylinder position and
    path, dug and refilled without the object). Both are scored by their largest z before the
    sample where the object run's gap first fell below d, so the two stretches are the same
    samples of the same path. (On a spiral the gap swings by a loop's diameter, so "before the
    gap first fell below d" is stricter than the detection curve's "stopped at a gap of at
    least d".) The AUC is P(an object score > a control score) over all trial scores against
    all control scores (unpaired; ties one half: the Mann–Whitney statistic), with a 95 %
    bootstrap interval that resamples whole packings; ``paired`` is the share of pairs in
    which the trial scores above its own control (ties one half), with a Clopper–Pearson
    interval on the wins. The ROC gives, at each z̄ of :data:`ROC_LEVELS`, the share of object
    scores at or above z̄ (stopped before d) and of control scores (a false stop over the same
    stretch). ``left_out`` counts the trials without a sham-buried control, stored before the
    gaps were recorded, or recorded on other detection distances."""
    distances = [float(d) for d in distances_m]
    unknown = [d for d in distances if d not in DETECTION_DISTANCES_M]
    if unknown:
        raise InvalidInputError(f"distances {unknown} are not among the recorded ones {DETECTION_DISTANCES_M}")
    out: dict[str, list[dict[str, Any]]] = {}
    for m, rs in _grains_at_mv_star(results).items():
        controls = {_control_key(r.spec): r for r in rs if r.empty and _control_key(r.spec) is not None}
        objs = [r for r in rs if not r.empty]
        pairs = [
            (r, controls[_path_key(r.spec)])
            for r in objs
            if r.gap_first_below is not None and r.current_grids and _path_key(r.spec) in controls
        ]
        if not pairs:
            continue
        left_out = len(objs) - len(pairs)
        rows = []
        for d in distances:
            k = DETECTION_DISTANCES_M.index(d)
            by_packing: dict[int, list[tuple[float, float]]] = {}
            for obj, ctl in pairs:
                i = obj.gap_first_below[k]  # type: ignore[index]
                if i is None:
                    continue
                by_packing.setdefault(obj.spec.seed, []).append(
                    (_max_before(obj.z_records, i), _max_before(ctl.z_records, i))
                )
            scored = [p for ps in by_packing.values() for p in ps]
            if not scored:
                continue
            pos = np.array([p for p, _ in scored])
            neg = np.array([c for _, c in scored])
            auc = [_auc(pos, neg), None, None]
            if len(by_packing) >= 2:
                rng = np.random.default_rng(seed)
                groups = list(by_packing.values())
                boot = []
                for _ in range(n_resamples):
                    pick = [p for j in rng.integers(0, len(groups), len(groups)) for p in groups[j]]
                    boot.append(_auc(np.array([p for p, _ in pick]), np.array([c for _, c in pick])))
                auc[1], auc[2] = (float(v) for v in np.percentile(boot, [2.5, 97.5]))
            roc = [[u, float(np.mean(pos >= u)), float(np.mean(neg >= u))] for u in ROC_LEVELS]
            wins = float(np.sum(pos > neg) + 0.5 * np.sum(pos == neg))
            paired = stats.clopper_pearson(int(round(wins)), len(scored))
            rows.append(
                {
                    "d_m": d,
                    "pairs": len(scored),
                    "packings": len(by_packing),
                    "left_out": left_out,
                    "auc": auc,
                    "paired": [wins / len(scored), paired.low, paired.high],
                    "roc": roc,
                }
            )
        if rows:
            out[m] = rows
    return out


def operating_curve(results: Iterable[TrialResult]) -> dict[str, dict[str, Any]]:
    """ζ against the false-alarm rate as z̄ varies, per material (GRAINS at MV*), evaluated on
    the study's packings (the calibration chose its z̄ on packings of its own, seeds 0 to K).

    At each z̄ of :data:`Z_LEVELS`: the false alarms per hour of the controls (their alarm
    episodes at that z̄ over their scored probing, Garwood's 95 % interval), the share of
    object trials that stopped before contact (Clopper–Pearson) and their median ζ, from the
    same runs (:func:`outcome_at`). ``calibrated`` is the calibration's own z̄ and what it gave
    on the same runs. ``controls_left_out`` counts the controls stored before their crossings
    were recorded or counted on other z levels (they are not in the rate)."""
    out: dict[str, dict[str, Any]] = {}
    for m, rs in _grains_at_mv_star(results).items():
        objs = [r for r in rs if not r.empty]
        ctls = [r for r in rs if r.empty and r.z_upcrossings is not None and r.current_grids]
        if not objs or not ctls:
            continue
        left_out = sum(1 for r in rs if r.empty) - len(ctls)
        hours = sum(r.scored_s for r in ctls) / 3600
        rows = []
        for k, u in enumerate(Z_LEVELS):
            episodes = sum(r.z_upcrossings[k] if k < len(r.z_upcrossings) else 0 for r in ctls)  # type: ignore[index]
            outcomes = [outcome_at(r, u) for r in objs]
            # a ζ is a stop before contact (the records end there)
            zeta = [o.sensing_range_m for o in outcomes if o.sensing_range_m is not None]
            rows.append(
                {
                    "z": u,
                    "false_alarms_per_hour": (
                        _interval(stats.poisson_rate_interval(episodes, hours)) if hours > 0 else None
                    ),
                    "stopped": _interval(stats.clopper_pearson(len(zeta), len(objs))),
                    "zeta_median_m": float(np.median(zeta)) if zeta else None,
                }
            )
        g = summarize(objs + ctls).get(m)  # the same runs as the curve
        out[m] = {
            "trials": len(objs),
            "controls": len(ctls),
            "controls_left_out": left_out,
            "control_hours": hours,
            "curve": rows,
            "calibrated": None
            if g is None
            else {
                "z": g["threshold"],
                "false_alarms_per_hour": g["false_alarms_per_hour"],
                "zeta_median_m": g["zeta_median_m"],
            },
        }
    return out


def roc_markdown(doc: dict[str, Any]) -> str:
    """The AUC against d (:func:`roc_by_distance`) as a Markdown table."""
    roc = {m: rows for m, rows in (doc.get("roc") or {}).items() if rows}
    if not roc:
        return "(none in this summary: no trial with a sham-buried control and its gaps recorded)"
    ds = sorted({row["d_m"] for rows in roc.values() for row in rows})
    head = "| material | " + " | ".join(f"d = {100 * d:g} cm" for d in ds) + " |"
    lines = [head, "|---" * (len(ds) + 1) + "|"]
    for m, rows in roc.items():
        by_d = {r["d_m"]: r for r in rows}
        cells = []
        for d in ds:
            r = by_d.get(d)
            if r is None:
                cells.append("–")
                continue
            a, w = r["auc"], r["paired"]
            cells.append(
                f"{a[0]:.2f}"
                + ("" if a[1] is None else f" ({a[1]:.2f}–{a[2]:.2f})")
                + f"; paired {100 * w[0]:.0f} % of {r['pairs']}"
            )
        lines.append(f"| {m} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def operating_markdown(doc: dict[str, Any], levels: Sequence[float] = OPERATING_LEVELS_SHOWN) -> str:
    """The operating curve (:func:`operating_curve`) as a Markdown table at ``levels`` and at
    each material's calibrated z̄."""
    oc = doc.get("operating_curve")
    if not oc:
        return "(none in this summary: no controls with their crossings recorded)"
    lines = [
        "| material | z̄ | false alarms per hour (95 % CI) | stopped before contact (95 % CI) | median ζ |",
        "|---|---|---|---|---|",
    ]

    def rate(v: list[float] | None) -> str:
        return "–" if v is None else f"{v[0]:.2g} ({v[1]:.2g}–{v[2]:.2g})"

    for m, e in oc.items():
        for row in e["curve"]:
            if not any(abs(row["z"] - u) < 1e-9 for u in levels):
                continue
            st = row["stopped"]
            med = "–" if row["zeta_median_m"] is None else f"{100 * row['zeta_median_m']:.1f} cm"
            lines.append(
                f"| {m} | {row['z']:g} | {rate(row['false_alarms_per_hour'])} | {100 * st[0]:.0f} % "
                f"({100 * st[1]:.0f}–{100 * st[2]:.0f}) | {med} |"
            )
        c = e.get("calibrated")
        if c is not None:
            med = "–" if c["zeta_median_m"] is None else f"{100 * c['zeta_median_m']:.1f} cm"
            lines.append(f"| {m} | **{c['z']:.2f}** (calibrated) | {rate(c['false_alarms_per_hour'])} | | {med} |")
    return "\n".join(lines)
