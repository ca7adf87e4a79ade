"""Study statistics: means with bootstrap CIs, paired differences, Wilcoxon, Holm.

The unit of analysis is the simulated user: a user's value of a metric under a condition is
its mean over the study's paths. Everything paired is paired by user (the same person, the
same seeds, under two conditions).

- mean and 95 % CI: ``scipy.stats.bootstrap`` (BCa, :data:`N_RESAMPLES` resamples) of the mean
  over users, each interval resampled by a generator seeded from its own values
  (:func:`interval_rng`): the interval is a function of the data alone (reruns, and a one-path
  study's overall and per-path tables, agree), and the resampling noise of two intervals is
  independent (one seed shared by every interval had moved them all the same way);
- paired difference against the baseline: the per-user differences, their mean and its
  bootstrap CI (resampling users, i.e. pairs);
- ``scipy.stats.wilcoxon`` signed-rank p-value of those differences (two-sided; zeros dropped;
  with zeros or ties among few pairs, over their sign patterns: :func:`wilcoxon_p`);
- Holm's step-down correction of those p-values across the conditions that have a test, per
  metric (:func:`holm`: scipy has none); a condition whose differences are all zero has none.

A user's value is the mean over the paths only when the user has a finite value on every path
of that condition (a mean over fewer paths would pair unlike things); otherwise the user is
left out of that condition, and of its pairs.
"""

from __future__ import annotations

import functools
import hashlib
import math
import warnings
from collections.abc import Sequence

import numpy as np
from scipy import stats

N_RESAMPLES = 10_000
"""Bootstrap resamples per interval: an end's resampling noise is ~0.03 standard errors of the
mean (~0.06 at 2,000; ``benchmarks/bench_bootstrap.py``)."""


def interval_rng(x: np.ndarray) -> np.random.Generator:
    """The generator that resamples the values ``x`` (float64, in the users' order): seeded
    from their bytes, so the same values get the same interval on every machine and run."""
    digest = hashlib.blake2b(np.ascontiguousarray(x, dtype=np.float64).tobytes(), digest_size=16).digest()
    return np.random.default_rng(int.from_bytes(digest, "little"))


def holm(pvalues: Sequence[float | None]) -> list[float | None]:
    """Holm (1979) adjusted p-values; ``None`` (and NaN) entries are left out of the family and
    come back ``None``.

    With the m p-values sorted ascending, p_(1) ≤ … ≤ p_(m), the adjusted value of the i-th
    is max_{j ≤ i} min(1, (m − j + 1)·p_(j)); rejecting every hypothesis whose adjusted p is
    ≤ α is Holm's step-down test at family-wise level α.
    """
    idx = [i for i, p in enumerate(pvalues) if p is not None and not math.isnan(p)]
    m = len(idx)
    order = sorted(idx, key=lambda i: pvalues[i])  # type: ignore[arg-type, return-value]
    out: list[float | None] = [None] * len(pvalues)
    running = 0.0
    for rank, i in enumerate(order):
        p = pvalues[i]
        assert p is not None
        running = max(running, min(1.0, (m - rank) * p))
        out[i] = running
    return out


def mean_ci(x: np.ndarray, level: float = 0.95) -> tuple[float, float | None, float | None]:
    """(mean, low, high): the BCa bootstrap interval of the mean, resampled by
    :func:`interval_rng` of ``x``; a point if all values agree; no interval (None, None) over
    one value."""
    x = np.asarray(x, dtype=float)
    return _mean_ci(x.tobytes(), level)


@functools.lru_cache(maxsize=1024)
def _mean_ci(data: bytes, level: float) -> tuple[float, float | None, float | None]:
    # cached by value: a one-path study's per-path figures are its overall ones, computed once
    x = np.frombuffer(data, dtype=np.float64)
    m = float(np.mean(x))
    if len(x) < 2:
        return m, None, None
    if np.all(x == x[0]):
        return m, m, m
    for method in ("BCa", "percentile"):  # BCa's jackknife can degenerate (NaN ends): percentile then
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            r = stats.bootstrap((x,), np.mean, confidence_level=level, n_resamples=N_RESAMPLES, method=method,
                                rng=interval_rng(x))  # fmt: skip
        lo, hi = float(r.confidence_interval.low), float(r.confidence_interval.high)
        if math.isfinite(lo) and math.isfinite(hi):
            break
    return m, lo, hi


EXACT_SIGNS = 13
"""Up to this many non-zero differences with zeros or ties among them, the Wilcoxon p is exact
(every sign pattern, 2¹³ = 8,192); up to :data:`SAMPLED_SIGNS`, from 9,999 sampled patterns."""
SAMPLED_SIGNS = 25
"""Above this many non-zero differences, scipy's normal approximation (with its tie correction)."""


def wilcoxon_p(d: np.ndarray) -> float | None:
    """Two-sided Wilcoxon signed-rank p-value of paired differences; None when every
    difference is 0 (no test possible).

    Zero differences are dropped (Wilcoxon's rule, scipy's default). Where there are zeros or
    ties, scipy's default takes the normal approximation, on the non-zero differences alone:
    on a few of them (a count such as passivity violations, non-zero for 5 of 20 users) it gave
    p = 0.025 where the exact test's least p is 2/2⁵ = 0.0625. There, the null distribution is
    the statistic's over sign patterns of the non-zero differences (``scipy.stats.PermutationMethod``;
    ranks as they are, ties averaged): all of them up to :data:`EXACT_SIGNS`, 9,999 drawn (from a
    generator seeded by the values, so a rerun gives the same p; a sampled p is at least
    1/10,000) up to :data:`SAMPLED_SIGNS`. Without zeros or ties scipy's own choice stands
    (exact up to 50 pairs)."""
    d = np.asarray(d, dtype=float)
    if len(d) == 0 or np.all(d == 0.0):
        return None
    nonzero = d[d != 0.0]
    uneven = len(nonzero) < len(d) or len(np.unique(np.abs(nonzero))) < len(nonzero)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        if uneven and len(nonzero) == 1:  # two sign patterns, one as extreme as the other
            p = 1.0
        elif uneven and len(nonzero) <= SAMPLED_SIGNS:
            signs = stats.PermutationMethod(n_resamples=9_999, random_state=interval_rng(nonzero))
            p = float(stats.wilcoxon(nonzero, method=signs).pvalue)  # 2ⁿ ≤ 9,999: every pattern, exact
        else:
            p = float(stats.wilcoxon(d).pvalue)
    return p if math.isfinite(p) else None


def per_user(rows: Sequence[dict], column: str, scale: float = 1.0) -> dict[str, dict[int, float]]:
    """condition → {user: mean over paths of ``column``·scale}: a user with no finite value on
    one of the condition's paths (a path of any row of that condition) is left out."""
    acc: dict[str, dict[int, list[float]]] = {}
    paths: dict[str, set] = {}
    for r in rows:
        c = r["condition"]
        paths.setdefault(c, set()).add(r.get("path_file"))
        v = r.get(column)
        if v is None or not math.isfinite(float(v)):
            continue
        acc.setdefault(c, {}).setdefault(int(r["user"]), []).append(float(v) * scale)
    return {c: {u: float(np.mean(vs)) for u, vs in us.items() if len(vs) == len(paths[c])} for c, us in acc.items()}


def compare(values: dict[str, dict[int, float]], conditions: Sequence[str], baseline: str) -> dict:
    """Per condition: n, mean, CI; against the baseline: paired mean difference, CI, p, Holm p
    (and ``holm_family``, the number of conditions Holm's correction counted)."""
    out: dict[str, dict] = {}
    base = values.get(baseline, {})
    raw_p: list[float | None] = []
    for c in conditions:
        v = values.get(c, {})
        users = sorted(v)
        m, lo, hi = mean_ci(np.array([v[u] for u in users])) if users else (None, None, None)
        entry: dict = {"n_users": len(users), "mean": m, "ci95": [lo, hi]}
        if c != baseline:
            paired = sorted(set(v) & set(base))
            d = np.array([v[u] - base[u] for u in paired])
            dm, dlo, dhi = mean_ci(d) if len(d) else (None, None, None)
            p = wilcoxon_p(d) if len(d) else None
            entry.update({"n_pairs": len(paired), "diff_mean": dm, "diff_ci95": [dlo, dhi], "p_wilcoxon": p})
            raw_p.append(p)
        out[c] = entry
    adj = holm(raw_p)
    family = sum(p is not None for p in raw_p)
    k = 0
    for c in conditions:
        if c != baseline:
            out[c]["p_holm"] = adj[k]
            out[c]["holm_family"] = family
            k += 1
    return out
