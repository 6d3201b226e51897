"""Choosing the alarm threshold z̄ for a stated false-alarm rate (issue 14).

The paper's rule takes z̄ as the largest z of one calibration run, so a later run of the same
length exceeds it with probability about one half: the false-alarm rate it delivers is set by
the calibration's length, not chosen. The rules here choose z̄ for a target rate λ* of false
alarms per hour of probing, from an extreme-value fit to the z-score streams of K empty
packings, and report the fit they rest on:

* :func:`block_maxima` — the maxima of blocks of B samples follow a Gumbel (or GEV) law; z̄
  is the level a block maximum exceeds with probability ``1 - exp(-λ* · B / (fs · 3600))``,
  the block length entering through the number of blocks in an hour.
* :func:`peaks_over_threshold` — exceedances of a high threshold u are declustered into
  alarm episodes (runs declustering); the episodes' peak excesses follow a generalised Pareto
  law, and z̄ is the level where (episodes per hour) × P(excess > z̄ − u) = λ*.
* Both return the upper end of a bootstrap over packings (whole streams resampled) as z̄,
  so that the delivered rate is at most λ* with the stated confidence (default 95 %).
* :func:`paper_max` — the paper's rule, kept for reproducing the paper.

They refuse (:class:`InsufficientDataError`, :class:`PoorFitError`) rather than extrapolate
silently: when the target return period 1/λ* is longer than :data:`MAX_EXTRAPOLATION` times
the probing time the fit rests on, or when a goodness-of-fit test rejects the fitted law.

The laws are fitted, by default, to ``y = sign(z) z**2 / 2`` rather than to z (``domain``).
Under the detector's null model z is Gaussian; then y has an exponential tail, whose block
maxima reach the Gumbel law fast, while the maxima of z itself approach it only
logarithmically slowly (Hall 1979): a GEV fitted to maxima of z finds the "penultimate",
bounded-tail shape and puts z̄ too low. Measured on a Gaussian AR(1) stream (φ = 0.5, 62.5 Hz,
blocks of 2 s), a GEV fitted to maxima of z gives about 2 alarms an hour for λ* = 1 even from
75 000 blocks; fitted to y, Gumbel and GEV both give 0.8-1.2. The transform is monotone, so a
score distribution with a heavier tail shows up in the fitted law and its goodness of fit.

The fits use scipy's distributions (``scipy.stats.genextreme``, ``gumbel_r``, ``genpareto``)
and its Kolmogorov–Smirnov test, which are maintained and tested, rather than new code.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy import stats as _st
from scipy.signal import lfilter as _lfilter

from grains._errors import CalibrationError, InvalidInputError

__all__ = [
    "MAX_EXTRAPOLATION",
    "MIN_PACKINGS",
    "GOF_ALPHA",
    "ThresholdFitError",
    "InsufficientDataError",
    "PoorFitError",
    "SHAPE_ALPHA",
    "ThresholdFit",
    "block_maxima",
    "peaks_over_threshold",
    "paper_max",
    "tail_warning",
    "alarm_episodes",
    "gaussian_ar1",
]

#: The longest extrapolation allowed: the target return period ``1 / λ*`` may be at most this
#: many times the probing time the fit rests on. An extreme-value fit extrapolates a tail
#: measured on the data, and the error grows with the distance: measured on Gaussian AR(1)
#: streams (``benchmarks/threshold_rate.py``), the Gumbel rule for λ* = 1/h delivers 0.2-1.1
#: alarms an hour from 5 min of probing (12×) and 0.4-1.3 from 25 min (2.4×); the GEV and
#: GPD rules scatter far more at 12×. At 20× a 1 h target rests on 3 min of probing, about the
#: least from which the Gumbel rule still gets within a factor of about 3; beyond it the shape
#: of the tail, which the data barely constrain, decides the answer. So 5 packings of 60 s
#: (5 min) support λ* ≥ 0.6 per hour, and 0.01 per hour would need 5 h of probing.
MAX_EXTRAPOLATION = 20.0

#: The fewest packings (independent streams) a fit may rest on (issue 14: K ≥ 5).
MIN_PACKINGS = 5

#: A goodness-of-fit p-value below this refuses the fit.
GOF_ALPHA = 0.01

#: The fewest block maxima or declustered episodes a fit may rest on.
MIN_EXTREMES = 30


class ThresholdFitError(CalibrationError):
    """A threshold rule refused to choose z̄ from the data it was given."""


class InsufficientDataError(ThresholdFitError):
    """Too little probing (or too few packings, blocks or episodes) for the requested rate."""


class PoorFitError(ThresholdFitError):
    """The extreme-value law does not fit the data (goodness-of-fit p below :data:`GOF_ALPHA`)."""


@dataclass(frozen=True, eq=False)
class ThresholdFit:
    """A threshold z̄ and what it rests on.

    Attributes
    ----------
    rule : str
        ``"gumbel_block_maxima"``, ``"gev_block_maxima"``, ``"gpd_pot"`` (``"exponential_pot"``
        with the shape fixed at 0) or ``"paper_max"``.
    target_rate_per_hour : float
        λ*, false alarms per hour of probing (NaN for ``paper_max``, which has none).
    z_threshold : float
        The z̄ to use: the upper ``confidence`` bootstrap percentile of the fitted level (the
        point estimate when ``n_bootstrap`` is 0; the largest z for ``paper_max``).
    z_point : float
        The level fitted on all the packings as given.
    z_interval : tuple of float
        The two-sided bootstrap interval of the level, ``(1 - confidence)`` to ``confidence``
        percentiles (so its upper end is ``z_threshold``); ``(nan, nan)`` without a bootstrap.
    confidence : float
        The confidence of the upper bound (default 0.95).
    fit_params : dict
        The fitted law's parameters (scipy's names and conventions: ``c`` — scipy's shape,
        ``loc``, ``scale``), and for POT the threshold ``u`` and ``episodes_per_hour``.
    n_packings : int
        K, the number of streams (empty packings) the fit rests on.
    probing_hours : float
        Their total length, in hours of probing.
    n_extremes : int
        The block maxima (block rules) or declustered episodes (POT) the law was fitted to.
    block_samples : int
        B for the block rules; the declustering run length r for POT; 0 for ``paper_max``.
    gof_test : str
        The goodness-of-fit test (``"ks"``), ``""`` for ``paper_max``.
    gof_pvalue : float
        Its p-value (NaN for ``paper_max``). Parameters estimated from the same data make the
        Kolmogorov–Smirnov p conservative (too large), so a refusal is a clear misfit.
    sample_rate_hz : float
        fs of the streams.
    n_bootstrap : int
        The bootstrap resamples behind ``z_interval`` (those whose fit failed are dropped).
    domain : str
        What the law was fitted to: ``"square"`` — ``sign(z) z**2 / 2`` — or ``"z"``.
    """

    rule: str
    target_rate_per_hour: float
    z_threshold: float
    z_point: float
    z_interval: tuple[float, float]
    confidence: float
    fit_params: dict[str, float] = field(default_factory=dict)
    n_packings: int = 0
    probing_hours: float = 0.0
    n_extremes: int = 0
    block_samples: int = 0
    gof_test: str = ""
    gof_pvalue: float = float("nan")
    sample_rate_hz: float = 62.5
    n_bootstrap: int = 0
    domain: str = "z"

    def tail_warning(self) -> str | None:
        """A sentence when the Gumbel law's tail looks too light for these maxima (the GEV's
        shape is heavier, scipy's ``c < 0``, and the likelihood-ratio test rejects shape 0 at
        :data:`SHAPE_ALPHA`), so the stated rate may be optimistic; None otherwise."""
        return tail_warning(self.fit_params)

    def as_dict(self) -> dict[str, Any]:
        """The fields as plain Python values (for a calibration file)."""
        return {
            "rule": self.rule,
            "target_rate_per_hour": self.target_rate_per_hour,
            "z_threshold": self.z_threshold,
            "z_point": self.z_point,
            "z_interval": list(self.z_interval),
            "confidence": self.confidence,
            "fit_params": dict(self.fit_params),
            "n_packings": self.n_packings,
            "probing_hours": self.probing_hours,
            "n_extremes": self.n_extremes,
            "block_samples": self.block_samples,
            "gof_test": self.gof_test,
            "gof_pvalue": self.gof_pvalue,
            "sample_rate_hz": self.sample_rate_hz,
            "n_bootstrap": self.n_bootstrap,
            "domain": self.domain,
        }


# ---------------------------------------------------------------------------------------------
# checks


def _streams(streams: Sequence[Sequence[float] | np.ndarray], min_packings: int) -> list[np.ndarray]:
    if isinstance(streams, np.ndarray) and streams.ndim == 1:
        raise InvalidInputError("streams must be a list of z-score streams, one per packing, not one array")
    out = [np.asarray(s, dtype=np.float64).ravel() for s in streams]
    if len(out) < min_packings:
        raise InsufficientDataError(f"need z-score streams of at least {min_packings} packings, got {len(out)}")
    for i, s in enumerate(out):
        if s.size == 0:
            raise InvalidInputError(f"stream {i} is empty")
        if not np.all(np.isfinite(s)):
            raise InvalidInputError(f"stream {i} holds NaN or infinite z-scores")
    return out


def _positive(name: str, value: float) -> float:
    v = float(value)
    if not np.isfinite(v) or v <= 0:
        raise InvalidInputError(f"{name} must be positive and finite, got {value!r}")
    return v


def _check_length(rate: float, hours: float, factor: float) -> None:
    if 1.0 / rate > factor * hours:
        raise InsufficientDataError(
            f"a target of {rate:g} false alarms per hour is a return period of {1 / rate:g} h, more than "
            f"{factor:g} x the {hours:.4g} h of probing the fit would rest on: probe longer (at least "
            f"{1 / (rate * factor):.3g} h) or ask for a higher rate"
        )


def _upper(point: float, boot: np.ndarray, confidence: float) -> tuple[float, tuple[float, float], int]:
    boot = boot[np.isfinite(boot)]
    if boot.size == 0:
        return point, (float("nan"), float("nan")), 0
    lo, hi = np.percentile(boot, [100 * (1 - confidence), 100 * confidence])
    return float(hi), (float(lo), float(hi)), int(boot.size)


_DOMAINS = ("square", "z")


def _to_domain(z: np.ndarray | float, domain: str) -> Any:
    """The scores the law is fitted to: ``sign(z) z**2 / 2`` (``"square"``) or z itself."""
    return np.sign(z) * np.square(z) / 2 if domain == "square" else z


def _from_domain(y: float, domain: str) -> float:
    return float(np.sign(y) * np.sqrt(2 * abs(y))) if domain == "square" else float(y)


def _check_domain(domain: str) -> str:
    if domain not in _DOMAINS:
        raise InvalidInputError(f"domain must be one of {_DOMAINS}, got {domain!r}")
    return domain


def _rng(seed: int | np.random.Generator | None) -> np.random.Generator:
    return seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)


# ---------------------------------------------------------------------------------------------
# block maxima

_BLOCK_LAWS = {"genextreme": (_st.genextreme, "gev_block_maxima"), "gumbel_r": (_st.gumbel_r, "gumbel_block_maxima")}


def _block_max(streams: list[np.ndarray], b: int) -> np.ndarray:
    parts = [s[: (s.size // b) * b].reshape(-1, b).max(axis=1) for s in streams if s.size >= b]
    return np.concatenate(parts) if parts else np.empty(0)


def _block_level(maxima: np.ndarray, law: Any, p_block: float, domain: str) -> tuple[float, tuple[float, ...]]:
    params = law.fit(_to_domain(maxima, domain))
    return _from_domain(float(law.isf(p_block, *params)), domain), tuple(float(v) for v in params)


def block_maxima(
    streams: Sequence[Sequence[float] | np.ndarray],
    target_rate_per_hour: float = 1.0,
    *,
    sample_rate_hz: float = 62.5,
    block_samples: int | None = None,
    block_seconds: float = 2.0,
    law: str = "gumbel_r",
    domain: str = "square",
    n_bootstrap: int = 200,
    confidence: float = 0.95,
    seed: int | np.random.Generator | None = 0,
    max_extrapolation: float = MAX_EXTRAPOLATION,
    min_packings: int = MIN_PACKINGS,
) -> ThresholdFit:
    """z̄ for ``target_rate_per_hour`` false alarms per hour from a fit to block maxima.

    Each stream is cut into blocks of ``block_samples`` samples (default ``block_seconds`` —
    2 s, about one loop of the paper's spiral — at ``sample_rate_hz``; pass the trajectory's
    ``period_samples`` to block by loop); an incomplete last block is dropped. The maxima of
    all blocks, in ``domain`` (default ``"square"``: ``sign(z) z**2 / 2``, see the module's
    notes), are fitted with ``scipy.stats.gumbel_r`` (``law="gumbel_r"``, the default) or
    ``genextreme`` (``law="genextreme"``) by maximum likelihood, and the level is the z with
    ``P(block max > z) = 1 - exp(-λ* · B / (fs · 3600))`` — an hour holds ``fs · 3600 / B``
    blocks, and alarms at λ* an hour leave a block free of them with probability
    ``exp(-λ* B / (fs 3600))``. Gumbel is the default because the GEV's shape is barely
    constrained by a few hundred maxima (measured: on 5 streams of 60 s the GEV's z̄ gives
    0-6 alarms an hour across seeds for λ* = 1, Gumbel's 0.5-1.8); the Gumbel restriction is
    tested against the GEV by a likelihood ratio and reported (``fit_params["gev_shape_c"]``,
    ``["shape_lr_pvalue"]``; scipy's ``c < 0`` is a heavier tail than Gumbel's, which Gumbel
    would under-estimate). The bootstrap refits on ``n_bootstrap`` resamples of whole streams; ``z_threshold``
    is their ``confidence`` percentile.

    Raises
    ------
    InsufficientDataError
        Fewer than ``min_packings`` streams, fewer than 30 blocks, or a return period
        ``1/λ*`` beyond ``max_extrapolation`` × the probing time.
    PoorFitError
        The Kolmogorov–Smirnov test of the fitted law on the block maxima gives p < 0.01.
    """
    if law not in _BLOCK_LAWS:
        raise InvalidInputError(f"law must be one of {sorted(_BLOCK_LAWS)}, got {law!r}")
    dist, rule = _BLOCK_LAWS[law]
    domain = _check_domain(domain)
    zs = _streams(streams, min_packings)
    fs = _positive("sample_rate_hz", sample_rate_hz)
    rate = _positive("target_rate_per_hour", target_rate_per_hour)
    conf = float(confidence)
    if not 0.5 <= conf < 1:
        raise InvalidInputError(f"confidence must be in [0.5, 1), got {confidence!r}")
    b = int(round(_positive("block_seconds", block_seconds) * fs)) if block_samples is None else int(block_samples)
    if b < 1:
        raise InvalidInputError(f"block_samples must be >= 1, got {block_samples!r}")
    hours = sum(s.size for s in zs) / fs / 3600
    _check_length(rate, hours, max_extrapolation)
    maxima = _block_max(zs, b)
    if maxima.size < MIN_EXTREMES:
        raise InsufficientDataError(
            f"only {maxima.size} blocks of {b} samples in the streams; need at least {MIN_EXTREMES}"
        )
    # blocks with at least one alarm, for alarms arriving at λ* an hour (a Poisson process)
    p_block = -float(np.expm1(-rate * b / (fs * 3600)))
    if p_block >= 1:
        raise InvalidInputError(f"blocks of {b} samples are longer than the target return period; use shorter blocks")
    z_point, params = _block_level(maxima, dist, p_block, domain)
    gof = float(_st.kstest(_to_domain(maxima, domain), dist.cdf, args=params).pvalue)
    if not gof >= GOF_ALPHA:
        raise PoorFitError(
            f"the {law} law fits the {maxima.size} block maxima poorly (Kolmogorov-Smirnov p = {gof:.2g} < "
            f"{GOF_ALPHA}); not extrapolating from it"
        )
    extra: dict[str, float] = {}
    if law == "gumbel_r":
        # Gumbel is GEV with shape 0: a likelihood-ratio test of that restriction (chi-square, 1 df)
        y = _to_domain(maxima, domain)
        gev = _st.genextreme.fit(y)
        lr = 2 * float(np.sum(_st.genextreme.logpdf(y, *gev)) - np.sum(_st.gumbel_r.logpdf(y, *params)))
        extra = {"gev_shape_c": float(gev[0]), "shape_lr_pvalue": float(_st.chi2.sf(max(lr, 0.0), 1))}
        # Reported (ThresholdFit.tail_warning), not a refusal: on Gaussian null streams
        # (5 x 300 s) it rejects shape 0 in about 5 % of calibrations at the 1 % level (the tail
        # of y is exponential only in the limit), while the Gumbel level still delivers 0.5-2
        # alarms an hour in all of them.
    rng = _rng(seed)
    boot = np.full(int(n_bootstrap), np.nan)
    k = len(zs)
    for i in range(boot.size):
        pick = rng.integers(0, k, size=k)
        m = _block_max([zs[j] for j in pick], b)
        try:
            boot[i] = _block_level(m, dist, p_block, domain)[0]
        except (ValueError, RuntimeError, FloatingPointError):
            continue
    z_bar, interval, nb = _upper(z_point, boot, conf)
    names = ("c", "loc", "scale") if law == "genextreme" else ("loc", "scale")
    return ThresholdFit(
        rule=rule,
        target_rate_per_hour=rate,
        z_threshold=z_bar,
        z_point=z_point,
        z_interval=interval,
        confidence=conf,
        fit_params={**dict(zip(names, params, strict=True)), **extra},
        n_packings=k,
        probing_hours=hours,
        n_extremes=int(maxima.size),
        block_samples=b,
        gof_test="ks",
        gof_pvalue=gof,
        sample_rate_hz=fs,
        n_bootstrap=nb,
        domain=domain,
    )


#: The level of the likelihood-ratio test of Gumbel's shape 0 against the GEV below which a
#: heavier fitted tail is reported (:func:`tail_warning`).
SHAPE_ALPHA = 0.01


def tail_warning(fit_params: dict[str, float]) -> str | None:
    """What :meth:`ThresholdFit.tail_warning` says, from a fit's parameters (a Gumbel fit's
    ``gev_shape_c`` and ``shape_lr_pvalue``; the keys a calibration file stores with ``fit_``)."""
    c = fit_params.get("gev_shape_c", fit_params.get("fit_gev_shape_c"))
    p = fit_params.get("shape_lr_pvalue", fit_params.get("fit_shape_lr_pvalue"))
    if c is None or p is None or not (c < 0 and p < SHAPE_ALPHA):
        return None
    return (
        f"the block maxima's tail is heavier than Gumbel's (GEV shape c = {c:.2f}, likelihood-ratio "
        f"p = {p:.2g} < {SHAPE_ALPHA}): the stated false-alarm rate may be optimistic; probe more "
        "empty packings, or use the GEV (threshold rule gev_block_maxima), whose z̄ is higher"
    )


# ---------------------------------------------------------------------------------------------
# peaks over threshold


def _cluster_peaks(s: np.ndarray, u: float, r: int) -> np.ndarray:
    """Peaks of the clusters of exceedances of u; a cluster ends after r samples at or below u."""
    idx = np.flatnonzero(s > u)
    if idx.size == 0:
        return np.empty(0)
    starts = np.concatenate(([0], np.flatnonzero(np.diff(idx) > r) + 1))
    return np.maximum.reduceat(s[idx], starts)


def _pot_peaks(streams: list[np.ndarray], u: float, r: int) -> np.ndarray:
    parts = [_cluster_peaks(s, u, r) for s in streams]
    return np.concatenate(parts) if parts else np.empty(0)


def _pot_level(
    streams: list[np.ndarray],
    q: float,
    u_fixed: float | None,
    r: int,
    rate: float,
    hours: float,
    domain: str,
    free_shape: bool,
) -> tuple[float, float, float, np.ndarray, tuple[float, float]]:
    u = float(np.quantile(np.concatenate(streams), q)) if u_fixed is None else u_fixed
    peaks = _pot_peaks(streams, u, r)
    episodes_per_hour = peaks.size / hours
    if peaks.size < 2 or episodes_per_hour <= rate:
        return float("nan"), u, episodes_per_hour, peaks, (float("nan"), float("nan"))
    uy = float(_to_domain(u, domain))
    excess = _to_domain(peaks, domain) - uy
    if free_shape:
        c, _, scale = _st.genpareto.fit(excess, floc=0.0)
    else:  # shape 0: the exponential law, the generalised Pareto of the Gumbel domain
        c, _, scale = _st.genpareto.fit(excess, f0=0.0, floc=0.0)
    z = _from_domain(uy + float(_st.genpareto.isf(rate / episodes_per_hour, c, 0.0, scale)), domain)
    return z, u, episodes_per_hour, peaks, (float(c), float(scale))


def peaks_over_threshold(
    streams: Sequence[Sequence[float] | np.ndarray],
    target_rate_per_hour: float = 1.0,
    *,
    sample_rate_hz: float = 62.5,
    threshold: float | None = None,
    threshold_quantile: float = 0.995,
    run_samples: int | None = None,
    run_seconds: float = 0.5,
    free_shape: bool = True,
    domain: str = "square",
    n_bootstrap: int = 200,
    confidence: float = 0.95,
    seed: int | np.random.Generator | None = 0,
    max_extrapolation: float = MAX_EXTRAPOLATION,
    min_packings: int = MIN_PACKINGS,
) -> ThresholdFit:
    """z̄ for ``target_rate_per_hour`` false alarms per hour from a generalised Pareto fit.

    The high threshold u is ``threshold``, or else the ``threshold_quantile`` of all the
    z-scores pooled. Exceedances of u are declustered by runs: an episode ends once
    ``run_samples`` (default ``run_seconds`` — 0.5 s — at fs) consecutive samples are at or
    below u, so an episode is one alarm. The episodes' peak excesses over u (in ``domain``,
    as for :func:`block_maxima`) are fitted with ``scipy.stats.genpareto`` (location fixed at
    0; ``free_shape=False`` fixes the shape at 0, the exponential law); with ν episodes per
    hour of probing the level z solves ν × P(excess > z − u) = λ*.

    Measured on Gaussian AR(1) streams (5 × 60 s, λ* = 1): the free-shape fit gives z̄ too
    low (median about 3 alarms an hour at u the 0.98 or 0.995 quantile: the excesses of a
    Gaussian tail look bounded at these u), the exponential one too high (0.2-0.65 an hour).
    Prefer :func:`block_maxima` unless the scores' tail is known to be heavier. In the
    bootstrap over whole streams u is re-chosen in each resample (when it was a quantile).

    Raises
    ------
    InsufficientDataError
        Fewer than ``min_packings`` streams, fewer than 30 episodes, u already crossed no more
        than λ* times an hour, or a return period beyond ``max_extrapolation`` × the probing.
    PoorFitError
        The Kolmogorov–Smirnov test of the fitted law on the excesses gives p < 0.01.
    """
    zs = _streams(streams, min_packings)
    domain = _check_domain(domain)
    fs = _positive("sample_rate_hz", sample_rate_hz)
    rate = _positive("target_rate_per_hour", target_rate_per_hour)
    conf = float(confidence)
    if not 0.5 <= conf < 1:
        raise InvalidInputError(f"confidence must be in [0.5, 1), got {confidence!r}")
    q = float(threshold_quantile)
    if threshold is None and not 0.5 <= q < 1:
        raise InvalidInputError(f"threshold_quantile must be in [0.5, 1), got {threshold_quantile!r}")
    u_fixed = None if threshold is None else float(threshold)
    if u_fixed is not None and not np.isfinite(u_fixed):
        raise InvalidInputError(f"threshold must be finite, got {threshold!r}")
    r = int(round(_positive("run_seconds", run_seconds) * fs)) if run_samples is None else int(run_samples)
    if r < 1:
        raise InvalidInputError(f"run_samples must be >= 1, got {run_samples!r}")
    hours = sum(s.size for s in zs) / fs / 3600
    _check_length(rate, hours, max_extrapolation)
    z_point, u, nu, peaks, params = _pot_level(zs, q, u_fixed, r, rate, hours, domain, free_shape)
    if peaks.size < MIN_EXTREMES:
        raise InsufficientDataError(
            f"only {peaks.size} episodes above u = {u:.3g}; need at least {MIN_EXTREMES} (lower the threshold)"
        )
    if not np.isfinite(z_point):
        raise InsufficientDataError(
            f"u = {u:.3g} is crossed only {nu:.3g} times an hour, not more than the target {rate:g}: raise the rate"
        )
    excess = _to_domain(peaks, domain) - _to_domain(u, domain)
    gof = float(_st.kstest(excess, _st.genpareto.cdf, args=(params[0], 0.0, params[1])).pvalue)
    if not gof >= GOF_ALPHA:
        raise PoorFitError(
            f"the generalised Pareto law fits the {peaks.size} excesses over u = {u:.3g} poorly "
            f"(Kolmogorov-Smirnov p = {gof:.2g} < {GOF_ALPHA}); not extrapolating from it"
        )
    rng = _rng(seed)
    boot = np.full(int(n_bootstrap), np.nan)
    k = len(zs)
    for i in range(boot.size):
        pick = rng.integers(0, k, size=k)
        sample = [zs[j] for j in pick]
        h = sum(s.size for s in sample) / fs / 3600
        try:
            boot[i] = _pot_level(sample, q, u_fixed, r, rate, h, domain, free_shape)[0]
        except (ValueError, RuntimeError, FloatingPointError):
            continue
    z_bar, interval, nb = _upper(z_point, boot, conf)
    return ThresholdFit(
        rule="gpd_pot" if free_shape else "exponential_pot",
        target_rate_per_hour=rate,
        z_threshold=z_bar,
        z_point=z_point,
        z_interval=interval,
        confidence=conf,
        fit_params={
            "c": params[0],
            "loc": 0.0,
            "scale": params[1],
            "u": u,
            "episodes_per_hour": nu,
        },
        n_packings=k,
        probing_hours=hours,
        n_extremes=int(peaks.size),
        block_samples=r,
        gof_test="ks",
        gof_pvalue=gof,
        sample_rate_hz=fs,
        n_bootstrap=nb,
        domain=domain,
    )


# ---------------------------------------------------------------------------------------------
# the paper's rule, and helpers


def paper_max(streams: Sequence[Sequence[float] | np.ndarray], *, sample_rate_hz: float = 62.5) -> ThresholdFit:
    """The paper's rule: z̄ is the largest z seen in the calibration streams.

    Kept for reproducing the paper. It states no rate: a later run as long as the calibration
    exceeds it with probability about one half, so the rate it delivers is set by the
    calibration's length (about one alarm per calibration length of probing).
    """
    zs = _streams(streams, 1)
    fs = _positive("sample_rate_hz", sample_rate_hz)
    z = float(max(s.max() for s in zs))
    return ThresholdFit(
        rule="paper_max",
        target_rate_per_hour=float("nan"),
        z_threshold=z,
        z_point=z,
        z_interval=(float("nan"), float("nan")),
        confidence=float("nan"),
        n_packings=len(zs),
        probing_hours=sum(s.size for s in zs) / fs / 3600,
        sample_rate_hz=fs,
    )


def alarm_episodes(z: Sequence[float] | np.ndarray, threshold: float) -> int:
    """The number of alarm episodes in a z stream: runs of samples at or above ``threshold``, the
    detector's stopping rule (a stream that starts at or above it counts one). A detector stops
    at the first; on a stream that runs on, each separate crossing is a separate false alarm."""
    a = np.asarray(z, dtype=np.float64).ravel() >= float(threshold)
    if a.size == 0:
        return 0
    return int(a[0]) + int(np.count_nonzero(a[1:] & ~a[:-1]))


def gaussian_ar1(n: int, phi: float, seed: int | np.random.Generator | None = 0) -> np.ndarray:
    """A stationary Gaussian AR(1) stream ``x_t = phi x_{t-1} + e_t`` standardised to N(0, 1)
    marginals — the null model the threshold rules are tested and benchmarked on."""
    n = int(n)
    phi = float(phi)
    if n < 1 or not -1 < phi < 1:
        raise InvalidInputError(f"need n >= 1 and |phi| < 1, got n={n}, phi={phi}")
    rng = _rng(seed)
    e = rng.standard_normal(n) * np.sqrt(1 - phi * phi)
    e[0] = rng.standard_normal()  # start in the stationary law
    return _lfilter([1.0], [1.0, -phi], e)
