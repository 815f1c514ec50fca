"""Intervals for the results tables: paired bootstrap over episodes, and a two-level bootstrap over
training seeds and their episodes (seeds resampled as rliable's stratified bootstrap resamples runs, and
the evaluation episodes within them, a level of this project's own), percentile intervals.

Two methods' difference over training seeds comes in two forms. Runs of two methods with the same seed
index are separate trainings (the index gives them the same training-episode seeds and torch seed, but
their trajectories part at once; any likeness that leaves would only make resampling them apart
conservative), so `seeds_difference` resamples each method's seeds independently and only the evaluation
episodes, which every run plays, as pairs. `paired_seeds_difference` pairs seed s with seed s: right only
when both sides are the same trained network evaluated twice (under two neighbour-SVO sources, say), where
the seed's own luck cancels.

With the 2-3 training seeds affordable here, a bootstrap over seeds is anti-conservative: it cannot reach
far past the seed means it saw (`scripts/coverage_seeds.py` measures its coverage). `seed_t_interval` is
the classical interval on the per-seed means (Welch's for two methods, the paired t for one checkpoint
under two sources): the tables print it beside the bootstrap, and a difference counts as shown only when
both exclude 0.

All functions take an explicit seed and are deterministic.
"""
from __future__ import annotations

import math

import numpy as np


def bootstrap_mean(values: np.ndarray, resamples: int = 10_000, seed: int = 0, level: float = 0.95) -> tuple[float, float, float]:
    """(mean, low, high) of `values` (n,), resampling them with replacement."""
    v = np.asarray(values, dtype=float)
    if v.size == 0:
        return float("nan"), float("nan"), float("nan")
    rng = np.random.default_rng(seed)
    idx = rng.integers(0, v.size, size=(resamples, v.size))
    means = v[idx].mean(axis=1)
    lo, hi = np.quantile(means, [(1 - level) / 2, (1 + level) / 2])
    return float(v.mean()), float(lo), float(hi)


def paired_difference(a: np.ndarray, b: np.ndarray, resamples: int = 10_000, seed: int = 0,
                      level: float = 0.95) -> tuple[float, float, float]:
    """(mean of a - b, low, high): a and b (n,) are paired (the same evaluation episodes, in order)."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    if a.shape != b.shape:
        raise ValueError(f"paired samples need the same episodes: {a.shape} vs {b.shape}")
    return bootstrap_mean(a - b, resamples, seed, level)


def ratio_bootstrap(num: np.ndarray, den: np.ndarray, resamples: int = 10_000, seed: int = 0,
                    level: float = 0.95) -> tuple[float, float, float]:
    """(sum num / sum den, low, high), resampling the units (e.g. episodes) that hold num/den counts."""
    num, den = np.asarray(num, dtype=float), np.asarray(den, dtype=float)
    if den.sum() <= 0:
        return float("nan"), float("nan"), float("nan")
    rng = np.random.default_rng(seed)
    idx = rng.integers(0, num.size, size=(resamples, num.size))
    d = den[idx].sum(axis=1)
    r = num[idx].sum(axis=1) / np.where(d > 0, d, np.nan)
    lo, hi = np.nanquantile(r, [(1 - level) / 2, (1 + level) / 2])
    return float(num.sum() / den.sum()), float(lo), float(hi)


def seeds_bootstrap(groups: list[np.ndarray], resamples: int = 10_000, seed: int = 0,
                    level: float = 0.95) -> tuple[float, float, float]:
    """(mean, low, high) over training seeds: `groups[s]` holds seed s's per-episode values. Each resample
    draws the seeds with replacement, then episodes with replacement within each drawn seed; the
    statistic is the mean over seeds of the per-seed means. With one seed it reduces to bootstrap_mean."""
    groups = [np.asarray(g, dtype=float) for g in groups if len(g)]
    if not groups:
        return float("nan"), float("nan"), float("nan")
    rng = np.random.default_rng(seed)
    k = len(groups)
    stats = np.empty(resamples)
    pick = rng.integers(0, k, size=(resamples, k))
    for r in range(resamples):
        means = [groups[s][rng.integers(0, groups[s].size, groups[s].size)].mean() for s in pick[r]]
        stats[r] = np.mean(means)
    lo, hi = np.quantile(stats, [(1 - level) / 2, (1 + level) / 2])
    return float(np.mean([g.mean() for g in groups])), float(lo), float(hi)


def seeds_difference(a: list[np.ndarray], b: list[np.ndarray], resamples: int = 10_000, seed: int = 0,
                     level: float = 0.95) -> tuple[float, float, float]:
    """(mean over a's seeds - mean over b's seeds, low, high) for two methods trained separately: a[s] and
    b[t] hold the per-episode values of one training seed each, every run on the same evaluation episodes
    in the same order. Each resample draws a's seeds and b's seeds with replacement, independently (their
    counts may differ), and one resample of the episodes with replacement that every drawn run uses (the
    episodes stay paired across runs and methods: a crossed seeds x episodes bootstrap)."""
    A = np.stack([np.asarray(x, dtype=float) for x in a]) if len(a) else np.empty((0, 0))
    B = np.stack([np.asarray(x, dtype=float) for x in b]) if len(b) else np.empty((0, 0))
    if A.size == 0 or B.size == 0:
        return float("nan"), float("nan"), float("nan")
    if A.shape[1] != B.shape[1]:
        raise ValueError(f"{A.shape[1]} episodes against {B.shape[1]}: evaluate every run on the same episodes")
    rng = np.random.default_rng(seed)
    n = A.shape[1]
    stats = np.empty(resamples)
    for r in range(resamples):
        ep = rng.integers(0, n, n)
        sa, sb = rng.integers(0, len(A), len(A)), rng.integers(0, len(B), len(B))
        stats[r] = A[np.ix_(sa, ep)].mean() - B[np.ix_(sb, ep)].mean()
    lo, hi = np.quantile(stats, [(1 - level) / 2, (1 + level) / 2])
    return float(A.mean(axis=1).mean() - B.mean(axis=1).mean()), float(lo), float(hi)


def paired_seeds_difference(a: list[np.ndarray], b: list[np.ndarray], resamples: int = 10_000, seed: int = 0,
                            level: float = 0.95) -> tuple[float, float, float]:
    """Difference over training seeds where a[s] and b[s] are the same trained run evaluated twice (another
    neighbour-SVO source), each seed's episodes paired with the same episodes of the other side's seed of
    the same index: seeds_bootstrap of a[s] - b[s]. For two methods' separate trainings use
    seeds_difference."""
    if len(a) != len(b):
        raise ValueError(f"{len(a)} seeds against {len(b)}: pair the same number of training seeds")
    return seeds_bootstrap([np.asarray(x, float) - np.asarray(y, float) for x, y in zip(a, b)], resamples, seed, level)


def t_quantile(p: float, df: float) -> float:
    """The p-quantile (0.5 < p < 1) of Student's t with `df` > 0 degrees of freedom, by bisection on its
    CDF (the density integrated by Simpson's rule on a grid fine enough for 1e-6 here)."""
    if not (0.5 < p < 1.0) or df <= 0:
        raise ValueError(f"t_quantile needs 0.5 < p < 1 and df > 0, got p={p}, df={df}")
    logc = math.lgamma((df + 1) / 2) - math.lgamma(df / 2) - 0.5 * math.log(df * math.pi)

    def cdf_above_half(x: float) -> float:  # P(0 < T < x)
        n = 4000
        t = np.linspace(0.0, x, n + 1)
        f = np.exp(logc - (df + 1) / 2 * np.log1p(t * t / df))
        return float((x / n / 3) * (f[0] + f[-1] + 4 * f[1:-1:2].sum() + 2 * f[2:-1:2].sum()))

    lo, hi = 0.0, 1.0
    while cdf_above_half(hi) < p - 0.5:
        hi *= 2.0
        if hi > 1e7:
            return float("inf")
    for _ in range(60):
        mid = (lo + hi) / 2
        lo, hi = (mid, hi) if cdf_above_half(mid) < p - 0.5 else (lo, mid)
    return (lo + hi) / 2


def seed_t_interval(a: list[np.ndarray], b: list[np.ndarray], paired: bool,
                    level: float = 0.95) -> tuple[float, float, float] | None:
    """(difference, low, high) from the per-seed means alone: `paired` (a[s] and b[s] the same run under two
    sources) the t interval of the k per-seed differences (k - 1 degrees of freedom); otherwise Welch's
    interval for two independent sets of seed means (Welch-Satterthwaite degrees of freedom). Every run
    played the same evaluation episodes, so their shared effect cancels in the difference and the seed
    means' spread holds the rest. None when a side has fewer than two seeds (no spread to measure)."""
    ma = np.array([np.mean(np.asarray(x, dtype=float)) for x in a])
    mb = np.array([np.mean(np.asarray(x, dtype=float)) for x in b])
    q = (1 + level) / 2
    if paired:
        if len(ma) != len(mb) or len(ma) < 2:
            return None
        d = ma - mb
        se = d.std(ddof=1) / math.sqrt(len(d))
        half = 0.0 if se == 0 else t_quantile(q, len(d) - 1) * se
        return float(d.mean()), float(d.mean() - half), float(d.mean() + half)
    if len(ma) < 2 or len(mb) < 2:
        return None
    va, vb = ma.var(ddof=1) / len(ma), mb.var(ddof=1) / len(mb)
    diff = float(ma.mean() - mb.mean())
    if va + vb == 0:
        return diff, diff, diff
    df = (va + vb) ** 2 / (va ** 2 / (len(ma) - 1) + vb ** 2 / (len(mb) - 1))
    half = t_quantile(q, df) * math.sqrt(va + vb)
    return diff, diff - half, diff + half
