"""The label rule: the one place that turns a recording's events into per-frame labels.

Section 3.2.3 of the paper: the release moment is the spoken command minus the receiver's
reaction time (0.25 s); the 25 s around it (12.5 s each side) are kept; frames before the
release moment are *hold* (0), frames from it on are *release* (1). Frames outside the kept
window are *ignored* (-1): they still serve as the causal history of a window, never as
samples.

The window is a dataset's choice (``gripnet label DIR --before S --after S``): short
recordings need a shorter one. A window that the recording's start or end cuts is kept, with
a warning, while at least ``min_kept_s`` remain on each side of the release moment; less than
that is an error, since a sliver of one class is not a demonstration of it.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from gripnet.errors import LabelingError

HOLD, RELEASE, IGNORE = 0, 1, -1
CLASS_NAMES = ("hold", "release")


@dataclass(frozen=True)
class LabelRule:
    """Reaction time and the kept window around the release moment, in seconds."""

    reaction_time_s: float = 0.25
    keep_before_s: float = 12.5
    keep_after_s: float = 12.5
    min_kept_s: float = 2.0  # per side, where the recording's ends cut the window

    def __post_init__(self) -> None:
        for name, value in asdict(self).items():
            if not (math.isfinite(value) and value >= 0):
                raise LabelingError(
                    f"label rule field {name!r} must be a number >= 0, got {value!r}"
                )
        if self.keep_before_s <= 0 or self.keep_after_s <= 0:
            raise LabelingError("label rule: keep_before_s and keep_after_s must be > 0")

    def release_s(self, command_s: float) -> float:
        return command_s - self.reaction_time_s

    def to_dict(self) -> dict[str, float]:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> LabelRule:
        return cls(
            **{
                k: float(d[k])
                for k in ("reaction_time_s", "keep_before_s", "keep_after_s", "min_kept_s")
                if k in d
            }
        )


def keep_frames(
    release_s: float,
    n_frames: int,
    fps: float,
    rule: LabelRule,
    source: str,
    warnings: list[str] | None = None,
) -> tuple[int, int, int]:
    """``(start, release, stop)`` frame indices of the kept window ``[start, stop)``.

    ``release`` is the first frame at or after the release moment. A window cut by the
    recording's ends is kept when at least ``rule.min_kept_s`` remain on each side, and a
    warning naming the recording goes into ``warnings``; with less it is an error naming it.
    """
    release = math.ceil(release_s * fps - 1e-9)
    want_start = release - round(rule.keep_before_s * fps)
    want_stop = release + round(rule.keep_after_s * fps)
    start, stop = max(0, want_start), min(n_frames, want_stop)
    if (start, stop) == (want_start, want_stop):
        return start, release, stop
    have = n_frames / fps
    before_s, after_s = (release - start) / fps, (stop - release) / fps
    need = round(rule.min_kept_s * fps)
    if release - start < need or stop - release < need:
        raise LabelingError(
            f"{source}: too short for the label window: release at {release_s:.2f} s needs "
            f"[{release_s - rule.keep_before_s:.2f} s, {release_s + rule.keep_after_s:.2f} s) "
            f"but the recording covers [0, {have:.2f}) s, leaving {before_s:.2f} s before and "
            f"{after_s:.2f} s after the release moment (at least {rule.min_kept_s:g} s each "
            "needed); choose a shorter window with `gripnet label DIR --before S --after S` "
            "or a smaller --min-kept"
        )
    if warnings is not None:
        cut = " and ".join(
            side
            for side, is_cut in (("start", want_start < 0), ("end", want_stop > n_frames))
            if is_cut
        )
        warnings.append(
            f"{source}: the label window is cut by the recording's {cut}: {before_s:.2f} s of "
            f"{rule.keep_before_s:g} s kept before the release moment, {after_s:.2f} s of "
            f"{rule.keep_after_s:g} s after"
        )
    return start, release, stop


def frame_labels(
    meta: Mapping[str, Any], n_frames: int, fps: float, source: str = "recording"
) -> np.ndarray:
    """Per-frame labels (int8: 0 hold, 1 release, -1 ignore) from a labelled ``meta``.

    ``meta`` must carry ``events.release_s`` and the ``labeling.rule`` that produced it
    (``gripnet label`` writes both).
    """
    events = meta.get("events") or {}
    release_s = events.get("release_s")
    if release_s is None:
        raise LabelingError(
            f"{source}: not labelled yet (events.release_s is empty): run `gripnet label` on its dataset"
        )
    rule = LabelRule.from_dict((meta.get("labeling") or {}).get("rule", {}))
    start, release, stop = keep_frames(float(release_s), n_frames, fps, rule, source)
    labels = np.full(n_frames, IGNORE, dtype=np.int8)
    labels[start:release] = HOLD
    labels[release:stop] = RELEASE
    return labels
