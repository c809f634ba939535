"""The benchmark's statistics over episodes: the one definition of each.

* Over the seeds of one group (one agent on one scenario): :func:`summarize` gives, per metric of
  :data:`SUMMARY_METRICS`, :func:`mean_std_ci` (mean, sample standard deviation and the half-width
  of a 95 % Student-t interval of the mean) and the crash rate with a 95 % Wilson interval
  (:func:`wilson_interval`).
* Over scenarios and seeds, the RL field's way (Agarwal et al. 2021, "Deep Reinforcement Learning
  at the Edge of the Statistical Precipice"): the interquartile mean :func:`iqm` with a stratified
  percentile bootstrap interval (:func:`iqm_ci`), the probability of improvement
  (:func:`probability_of_improvement`) and the performance profile (:func:`performance_profile`).
* Paired differences (a learned agent against its base law on the same seeds):
  :func:`paired_mean_ci`, the paired bootstrap.

``crash_time`` is averaged over the crashed episodes only. Undefined values (a standard deviation
of one episode, a metric that is ``None`` in every episode) are ``None``, never NaN.

The episode metrics themselves are defined in :mod:`ship_course_env.metrics`.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from typing import Any

import numpy as np

from ship_course_env.metrics import EPISODE_METRICS

#: The metrics :func:`summarize` reduces (the episode metrics that are numbers).
SUMMARY_METRICS = tuple(k for k in EPISODE_METRICS if k not in ("crashed", "steps"))
#: Confidence level of the intervals.
CONFIDENCE = 0.95
#: Bootstrap resamples of the aggregate intervals.
BOOTSTRAP_RESAMPLES = 2000


def _stats() -> Any:
    # scipy.stats on first use: importing it costs ~1-2 s, which every process that only steps
    # episodes (and the start of a benchmark run) would otherwise pay.
    from scipy import stats

    return stats


def _special() -> Any:
    # The quantile functions that scipy.stats' ``t.ppf`` and ``norm.ppf`` call (same numbers):
    # scipy.special loads in about a quarter of scipy.stats' time, and a summary needs no more.
    from scipy import special

    return special


def mean_std_ci(values: Iterable[float | None], confidence: float = CONFIDENCE) -> dict[str, Any]:
    """Mean, sample standard deviation and Student-t CI half-width of the finite values.

    ``None`` and non-finite entries are left out (``n`` counts the rest); with no value every
    field is ``None``, with one value ``std`` and ``ci95`` are ``None``. Identical values give
    exactly that value as the mean and exactly zero spread (``x.mean()`` of equal numbers can
    round away from them, and the spread would then be a rounding artefact such as 1e-12).
    """
    x = np.array([v for v in values if v is not None and math.isfinite(v)], dtype=np.float64)
    n = int(x.size)
    if n == 0:
        return {"n": 0, "mean": None, "std": None, "ci95": None}
    if n == 1:
        return {"n": 1, "mean": float(x[0]), "std": None, "ci95": None}
    if np.all(x == x[0]):
        return {"n": n, "mean": float(x[0]), "std": 0.0, "ci95": 0.0}
    mean = float(x.mean())
    std = float(x.std(ddof=1))
    half = float(_special().stdtrit(n - 1, 0.5 + confidence / 2.0)) * std / math.sqrt(n)
    return {"n": n, "mean": mean, "std": std, "ci95": half}


def wilson_interval(successes: int, n: int, confidence: float = CONFIDENCE) -> tuple[float, float]:
    """Wilson score interval of a proportion (well behaved at 0 and 1, unlike the normal one)."""
    if n <= 0 or not 0 <= successes <= n:
        raise ValueError(f"successes={successes}, n={n}: need n >= 1 and 0 <= successes <= n")
    z = float(_special().ndtri(0.5 + confidence / 2.0))
    p = successes / n
    denom = 1.0 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denom
    # The bound at an extreme is exactly 0 or 1 in theory; rounding must not move it.
    lo = 0.0 if successes == 0 else max(0.0, centre - half)
    hi = 1.0 if successes == n else min(1.0, centre + half)
    return lo, hi


def summarize(episodes: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """Reduce the episode records of one group (same agent and scenario) over seeds.

    Returns ``{"episodes": n, "crash_rate": p, "crash_rate_ci95": [lo, hi],
    "METRIC": {"n", "mean", "std", "ci95"}, ...}`` for every metric in ``SUMMARY_METRICS``.
    """
    if not episodes:
        raise ValueError("episodes is empty: nothing to summarize")
    n = len(episodes)
    crashes = sum(bool(ep["crashed"]) for ep in episodes)
    lo, hi = wilson_interval(crashes, n)
    out: dict[str, Any] = {"episodes": n, "crash_rate": crashes / n, "crash_rate_ci95": [lo, hi]}
    for key in SUMMARY_METRICS:
        out[key] = mean_std_ci(ep.get(key) for ep in episodes)
    return out


# ---- aggregates over scenarios and seeds (the RL field's way) ----------------------------------


def iqm(values: np.ndarray) -> float:
    """Interquartile mean: the mean of the middle 50% of the values (25% trimmed each side)."""
    x = np.asarray(values, dtype=np.float64).reshape(-1)
    if x.size == 0:
        raise ValueError("iqm of no values")
    return float(_stats().trim_mean(x, 0.25))


def _bootstrap(
    samples: Sequence[np.ndarray], statistic: Any, seed: int, confidence: float
) -> tuple[float, float]:
    # Stratified bootstrap: each stratum (a scenario's runs of one agent) is resampled on its own,
    # scipy's unpaired multi-sample bootstrap; percentile intervals as in Agarwal et al. (2021).
    flat = np.concatenate([np.asarray(s, dtype=np.float64) for s in samples])
    if np.all(flat == flat[0]):
        v = float(statistic(*samples))  # identical values: the interval is exactly the value
        return v, v
    # A stratum of one value (a deterministic scenario) is a constant under resampling: two
    # copies of it are the same stratum for the statistic, and scipy needs two.
    strata = tuple(
        np.repeat(np.asarray(s, dtype=np.float64), 2 if len(s) == 1 else 1) for s in samples
    )
    res = _stats().bootstrap(
        strata,
        statistic,
        n_resamples=BOOTSTRAP_RESAMPLES,
        confidence_level=confidence,
        method="percentile",
        vectorized=True,
        paired=False,
        rng=np.random.default_rng(seed),
    )
    return float(res.confidence_interval.low), float(res.confidence_interval.high)


def iqm_ci(
    scores: Sequence[np.ndarray], seed: int = 0, confidence: float = CONFIDENCE
) -> dict[str, float]:
    """IQM of the pooled scores with a stratified bootstrap interval (one array per scenario)."""

    def statistic(*strata: np.ndarray, axis: int = -1) -> np.ndarray:
        return _stats().trim_mean(np.concatenate(strata, axis=axis), 0.25, axis=axis)

    point = iqm(np.concatenate([np.asarray(s, dtype=np.float64) for s in scores]))
    lo, hi = _bootstrap(scores, statistic, seed, confidence)
    return {"iqm": point, "low": lo, "high": hi}


def paired_mean_ci(
    differences: Sequence[float] | np.ndarray, seed: int = 0, confidence: float = CONFIDENCE
) -> dict[str, float]:
    """Mean of paired differences (one per seed: ``x_i - y_i`` on the same episode) with the
    paired bootstrap's percentile interval: the pairs are resampled together, so the interval
    holds only the spread that the pairing leaves. Identical differences (or one pair) give an
    interval of zero width at the value."""
    d = np.asarray(differences, dtype=np.float64).reshape(-1)
    if d.size == 0:
        raise ValueError("paired_mean_ci of no pairs")

    def statistic(x: np.ndarray, axis: int = -1) -> np.ndarray:
        return np.mean(x, axis=axis)

    lo, hi = _bootstrap([d], statistic, seed, confidence)
    return {"value": float(d.mean()), "low": lo, "high": hi}


def _prob_greater(x: np.ndarray, y: np.ndarray, axis: int = -1) -> np.ndarray:
    # P(X > Y) + P(X = Y) / 2 over all pairs (the Mann-Whitney statistic divided by n m).
    x = np.moveaxis(np.asarray(x), axis, -1)[..., :, None]
    y = np.moveaxis(np.asarray(y), axis, -1)[..., None, :]
    return np.mean((x > y) + 0.5 * (x == y), axis=(-2, -1))


def probability_of_improvement(
    x_scores: Sequence[np.ndarray],
    y_scores: Sequence[np.ndarray],
    seed: int = 0,
    confidence: float = CONFIDENCE,
) -> dict[str, float]:
    """``P(X > Y)``: per scenario the chance that a run of X beats one of Y (ties count half),
    averaged over scenarios; stratified bootstrap interval over both agents' runs."""
    if len(x_scores) != len(y_scores) or not x_scores:
        raise ValueError("probability_of_improvement needs the same scenarios for both agents")
    m = len(x_scores)

    def statistic(*strata: np.ndarray, axis: int = -1) -> np.ndarray:
        return np.mean([_prob_greater(strata[k], strata[m + k], axis) for k in range(m)], axis=0)

    point = float(np.mean([_prob_greater(x, y) for x, y in zip(x_scores, y_scores)]))
    lo, hi = _bootstrap([*x_scores, *y_scores], statistic, seed, confidence)
    return {"probability": point, "low": lo, "high": hi}


def performance_profile(scores: Sequence[np.ndarray], taus: np.ndarray) -> np.ndarray:
    """Fraction of runs whose score exceeds each ``tau``, every scenario weighted equally."""
    taus = np.asarray(taus, dtype=np.float64)
    return np.mean(
        [np.mean(np.asarray(s)[:, None] > taus[None, :], axis=0) for s in scores], axis=0
    )
