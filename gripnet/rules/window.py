"""The causal window every model decides on: ``k`` frames ``stride`` apart, ending at frame ``t``.

Training samples, split guards, export artifacts and the controller's frame buffer all take
their frames by this one definition, so a window cannot mean one thing in training and another
beside the robot.
"""

from __future__ import annotations

import numpy as np


def window_span(k: int, stride: int = 1) -> int:
    """Frames from a window's oldest to its newest frame, inclusive: ``(k-1)*stride + 1``."""
    return (int(k) - 1) * int(stride) + 1


def window_offsets(k: int, stride: int = 1) -> np.ndarray:
    """How many frames before the decision frame each window frame lies, oldest first."""
    return int(stride) * np.arange(int(k) - 1, -1, -1)


def window_rows(frames: np.ndarray, k: int, stride: int) -> np.ndarray:
    """Frame numbers ``[N, k]`` of the causal windows ending at ``frames``, oldest first.

    A window reaching before the recording repeats frame 0 (the clamp every reader uses).
    """
    offsets = window_offsets(k, stride)
    return np.maximum(np.asarray(frames, dtype=np.int64)[:, None] - offsets[None, :], 0)
