"""Release timing (Table 5): replay a recording's probabilities through the release policy.

Outcomes, relative to the labelled events of the recording:

* ``unsafe_early`` -- released before the receiver's grip was established (before first
  contact + ``grip_established_s``): the object falls;
* ``safe_early`` -- after the grip, before the commanded release minus the tolerance (the
  paper's Fig. 14 range: safe, if not what the worker prefers);
* ``on_time`` -- within ``tolerance_s`` of the commanded release;
* ``late`` -- more than ``tolerance_s`` after it;
* ``never`` -- no release before the recording ends.

Each replay is also graded once per handover (``event``: ``early`` / ``late`` / ``no_release`` /
``success``, :mod:`gripnet.evaluation.events`), the outcome the safety gate pools. A recording
whose labels never switch to release (``release_s`` None) counts any release as early.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gripnet.evaluation.events import EventConfig, event_outcome
from gripnet.rules.policy import PolicyConfig, ReleasePolicy

OUTCOMES = ("unsafe_early", "safe_early", "on_time", "late", "never")


@dataclass(frozen=True)
class TimingConfig:
    tolerance_s: float = 0.5
    grip_established_s: float = 0.0
    early_tolerance_s: float = 0.1  # event level: early = before release - this
    late_bound_s: float = 1.5  # event level: late = after release + this

    @property
    def events(self) -> EventConfig:
        return EventConfig(tolerance_s=self.early_tolerance_s, late_bound_s=self.late_bound_s)


@dataclass(frozen=True)
class ReleaseTiming:
    predicted_s: float | None
    minus_release_s: float | None  # predicted - commanded release (Table 5, first row)
    minus_contact_s: float | None  # predicted - first contact (Table 5, second row)
    outcome: str
    event: str | None = None  # per-handover grade (events.EVENT_OUTCOMES)


def decision_frames(n_frames: int, fps: float, period_s: float, start_s: float = 0.0) -> np.ndarray:
    """Frame indices the controller looks at: the newest frame every ``period_s`` seconds."""
    times = np.arange(start_s, n_frames / fps, period_s)
    return np.minimum(np.floor(times * fps + 1e-9).astype(int), n_frames - 1)


def replay_release(
    times_s: np.ndarray,
    p_release: np.ndarray,
    *,
    release_s: float | None,
    contact_s: float | None,
    policy: PolicyConfig,
    timing: TimingConfig | None = None,
) -> ReleaseTiming:
    """Feed the decisions at ``times_s`` to a fresh :class:`ReleasePolicy` and grade the result."""
    cfg = timing or TimingConfig()
    pol = ReleasePolicy(policy)
    for t, p in zip(times_s, p_release, strict=True):
        if pol.step(float(p), float(t), contact_s=contact_s):
            break
    t_rel = pol.release_t
    event = event_outcome(t_rel, release_s, cfg.events)
    if t_rel is None:
        return ReleaseTiming(None, None, None, "never", event)
    if release_s is None:  # the hand only holds: any release drops the object
        d_con = None if contact_s is None else t_rel - contact_s
        return ReleaseTiming(t_rel, None, d_con, "unsafe_early", event)
    d_rel = t_rel - release_s
    d_con = None if contact_s is None else t_rel - contact_s
    if contact_s is not None and t_rel < contact_s + cfg.grip_established_s:
        outcome = "unsafe_early"
    elif contact_s is None and d_rel < -cfg.tolerance_s:
        outcome = "unsafe_early"  # grip never seen: any early release is a drop, in doubt
    elif d_rel < -cfg.tolerance_s:
        outcome = "safe_early"
    elif d_rel <= cfg.tolerance_s:
        outcome = "on_time"
    else:
        outcome = "late"
    return ReleaseTiming(t_rel, d_rel, d_con, outcome, event)
