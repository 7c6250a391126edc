"""Confidence intervals for rates of events (releases early, trials that succeed, ...).

A rate measured on n trials says little on its own: 0 early releases in 50 trials is
compatible with a true rate of 7 %. The Clopper-Pearson ("exact") interval inverts the
binomial test, so it never covers less than its level, whatever the true rate -- the property
a safety claim needs, at the price of being a little wide. With k = 0 its upper end is
1 - (alpha / 2)^(1 / n), about 3.7 / n at 95 %.
"""

from __future__ import annotations

import math


def clopper_pearson(k: int, n: int, level: float = 0.95) -> tuple[float, float]:
    """The two-sided ``level`` Clopper-Pearson interval of a rate of ``k`` events in ``n`` trials."""
    from scipy.stats import beta

    if isinstance(k, bool) or isinstance(n, bool) or int(k) != k or int(n) != n:
        raise ValueError(f"k and n must be whole numbers, got k={k!r}, n={n!r}")
    k, n = int(k), int(n)
    if n < 1 or not 0 <= k <= n:
        raise ValueError(f"need 0 <= k <= n and n >= 1, got k={k}, n={n}")
    if not (0.0 < level < 1.0 and math.isfinite(level)):
        raise ValueError(f"level must lie in (0, 1), got {level!r}")
    alpha = 1.0 - level
    lo = 0.0 if k == 0 else float(beta.ppf(alpha / 2, k, n - k + 1))
    hi = 1.0 if k == n else float(beta.ppf(1 - alpha / 2, k + 1, n - k))
    return lo, hi
