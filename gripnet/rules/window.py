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


def causal_frame_indices(t: int, k: int, stride: int = 1) -> np.ndarray:
    """Frame indices ``t-(k-1)*stride, ..., t`` of a causal window, clamped at frame 0."""
    return np.maximum(int(t) - int(stride) * np.arange(int(k) - 1, -1, -1), 0)
