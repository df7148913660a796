"""Bootstrap statistics over games (numpy only, seeded).

The unit of resampling is the game: seeds of one game are averaged first (:func:`game_means`), so a
game played with more seeds does not weigh more, and paired comparisons resample the same games for
both lineups.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

__all__ = ["Interval", "PairedTest", "bootstrap_ci", "paired_bootstrap", "game_means", "holm"]

N_RESAMPLES = 2000
DEFAULT_SEED = 0


@dataclass(frozen=True)
class Interval:
    """A mean and its percentile bootstrap confidence interval."""

    mean: float
    lo: float
    hi: float
    n: int

    def to_dict(self) -> dict[str, float]:
        return {"mean": self.mean, "lo": self.lo, "hi": self.hi, "n": self.n}

    def fmt(self, digits: int = 2) -> str:
        if self.n == 0:
            return "n/a"
        return f"{self.mean:.{digits}f} [{self.lo:.{digits}f}, {self.hi:.{digits}f}]"


@dataclass(frozen=True)
class PairedTest:
    """Mean of (a - b) over common games, its bootstrap CI and a two-sided bootstrap p-value."""

    a: str
    b: str
    diff: Interval
    p_value: float
    p_holm: float | None = None

    def to_dict(self) -> dict[str, Any]:
        return {
            "a": self.a,
            "b": self.b,
            **{f"diff_{k}": v for k, v in self.diff.to_dict().items()},
            "p_value": self.p_value,
            "p_holm": self.p_holm,
        }


def game_means(
    rows: Iterable[Mapping[str, Any]], metric: str, unit: Sequence[str] = ("scenario", "game_id")
) -> dict[tuple, float]:
    """unit key -> mean of ``metric`` over that game's seeds (rows with None for the metric are skipped)."""
    sums: dict[tuple, list[float]] = {}
    for r in rows:
        v = r.get(metric)
        if v is None:
            continue
        sums.setdefault(tuple(r[k] for k in unit), []).append(float(v))
    return {k: float(np.mean(v)) for k, v in sums.items()}


def bootstrap_ci(
    values: Sequence[float] | np.ndarray,
    level: float = 0.95,
    n_resamples: int = N_RESAMPLES,
    seed: int = DEFAULT_SEED,
) -> Interval:
    """Percentile bootstrap CI of the mean of ``values`` (one value per game)."""
    x = np.asarray(values, dtype=np.float64)
    n = len(x)
    if n == 0:
        return Interval(float("nan"), float("nan"), float("nan"), 0)
    mean = float(x.mean())
    if n == 1:
        return Interval(mean, mean, mean, 1)
    boot = _resample_means(x, n_resamples, seed)
    alpha = (1.0 - level) / 2
    lo, hi = np.quantile(boot, [alpha, 1 - alpha])
    # the sample mean is always inside its own interval (guards against rounding in degenerate data)
    return Interval(mean, float(min(lo, mean)), float(max(hi, mean)), n)


def paired_bootstrap(
    a: Mapping[tuple, float],
    b: Mapping[tuple, float],
    names: tuple[str, str] = ("a", "b"),
    level: float = 0.95,
    n_resamples: int = N_RESAMPLES,
    seed: int = DEFAULT_SEED,
) -> PairedTest:
    """Paired bootstrap over the games both lineups played: the mean difference a - b, its percentile
    CI, and a two-sided bootstrap p-value of "no difference": twice the smaller share of resampled mean
    differences on either side of 0, ``min(1, 2 (1 + min(#{d* <= 0}, #{d* >= 0})) / (1 + R))``, so
    that p < 1 - level exactly when the CI excludes 0 (up to the +1 of the estimate)."""
    keys = sorted(set(a) & set(b))
    d = np.array([a[k] - b[k] for k in keys], dtype=np.float64)
    n = len(d)
    if n == 0:
        return PairedTest(*names, Interval(float("nan"), float("nan"), float("nan"), 0), float("nan"))
    mean = float(d.mean())
    boot = _resample_means(d, n_resamples, seed) if n > 1 else np.full(n_resamples, mean)
    alpha = (1.0 - level) / 2
    lo, hi = np.quantile(boot, [alpha, 1 - alpha])
    tol = 1e-12 * max(1.0, float(np.abs(d).max()))
    below = int(np.count_nonzero(boot <= tol))
    above = int(np.count_nonzero(boot >= -tol))
    p = 1.0 if n == 1 else min(1.0, 2.0 * (1 + min(below, above)) / (1 + n_resamples))
    return PairedTest(*names, Interval(mean, float(min(lo, mean)), float(max(hi, mean)), n), p)


def holm(p_values: Sequence[float]) -> list[float]:
    """Holm-Bonferroni adjusted p-values (same order as given; NaN stays NaN)."""
    p = np.asarray(p_values, dtype=np.float64)
    out = np.full(len(p), np.nan)
    ok = np.flatnonzero(~np.isnan(p))
    order = ok[np.argsort(p[ok], kind="stable")]
    m, running = len(order), 0.0
    for rank, i in enumerate(order):
        running = max(running, min(1.0, (m - rank) * p[i]))
        out[i] = running
    return out.tolist()


def _resample_means(x: np.ndarray, n_resamples: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    n = len(x)
    out = np.empty(n_resamples)
    step = max(1, 4_000_000 // max(n, 1))  # bound the index array's memory
    for start in range(0, n_resamples, step):
        k = min(step, n_resamples - start)
        idx = rng.integers(0, n, size=(k, n))
        out[start : start + k] = x[idx].mean(axis=1)
    return out
