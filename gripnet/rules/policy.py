"""The release policy: when a stream of release probabilities becomes a release.

One implementation, used by the controller and by the offline release-timing evaluation, so
that a reported release time is the time the controller would have released.

Rules (any doubt means hold):

* a decision is *release* when P(release) >= threshold, else *hold* (a threshold above 1
  never releases);
* the policy releases after ``k`` consecutive release decisions;
* optionally not before ``min_wait_s`` after the first contact (a worker's preferred waiting
  time from profiling), when the contact time is known;
* a release is latched: once released, it stays released;
* an invalid input (NaN probability, flagged frame) counts as hold and resets the run.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

#: Seconds between decisions (Table 3): the one default every controller, replay and CLI uses.
DEFAULT_PERIOD_S = 0.25


@dataclass(frozen=True)
class PolicyConfig:
    threshold: float = 0.5
    k_consecutive: int = 2
    min_wait_s: float = 0.0
    period_s: float = DEFAULT_PERIOD_S

    def __post_init__(self) -> None:
        # A threshold above 1 is legal: no probability reaches it, so the policy never
        # releases (what a capped operating point gives when no threshold meets the cap).
        if not (self.threshold >= 0.0):
            raise ValueError(f"policy threshold must be a number >= 0, got {self.threshold}")
        if self.k_consecutive < 1:
            raise ValueError(f"policy k_consecutive must be >= 1, got {self.k_consecutive}")
        if not (self.min_wait_s >= 0 and math.isfinite(self.min_wait_s)):
            raise ValueError(f"policy min_wait_s must be >= 0, got {self.min_wait_s}")
        if not (self.period_s > 0 and math.isfinite(self.period_s)):
            raise ValueError(f"policy period_s must be > 0, got {self.period_s}")


class ReleasePolicy:
    """Stateful: feed one probability per control period with :meth:`step`."""

    def __init__(self, config: PolicyConfig | None = None) -> None:
        self.config = config or PolicyConfig()
        self.reset()

    def reset(self) -> None:
        self.run = 0
        self.released = False
        self.release_t: float | None = None

    def step(
        self, p_release: float, t: float, *, contact_s: float | None = None, valid: bool = True
    ) -> bool:
        """Return True (release) or False (hold) for the decision at time ``t``."""
        if self.released:
            return True
        cfg = self.config
        ok = (
            valid
            and p_release is not None
            and math.isfinite(p_release)
            and p_release >= cfg.threshold
        )
        self.run = self.run + 1 if ok else 0
        waited = cfg.min_wait_s <= 0 or (contact_s is not None and t - contact_s >= cfg.min_wait_s)
        if self.run >= cfg.k_consecutive and waited:
            self.released = True
            self.release_t = t
        return self.released
