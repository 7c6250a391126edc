"""Building a controller from an export's manifest, and opening replay sources."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from gripnet.control.controller import ControllerConfig
from gripnet.errors import RecordingError
from gripnet.recording import FRAMES_FILE, read_meta
from gripnet.sensors import SensorLayout

# Frames above this multiple of the training data's maximum are out of range: the model has
# never seen such pressures, so its answer is a guess.
VALUE_MARGIN = 2.0


def controller_config(
    manifest: dict[str, Any],
    *,
    period_s: float = 0.25,
    timeout_s: float = 0.5,
    k_consecutive: int | None = None,
    min_wait_s: float | None = None,
    max_value: float | None = None,
    threshold: float | None = None,
) -> ControllerConfig:
    """Controller settings: the caller's where given, else the export's policy and data."""
    policy = manifest.get("policy") or {}
    data = manifest["training_data"]
    if max_value is None and data.get("value_max"):
        max_value = VALUE_MARGIN * float(data["value_max"])
    return ControllerConfig(
        period_s=period_s,
        timeout_s=timeout_s,
        max_value=max_value,
        k_consecutive=int(
            policy.get("k_consecutive", 2) if k_consecutive is None else k_consecutive
        ),
        min_wait_s=float(policy.get("min_wait_s", 0.0) if min_wait_s is None else min_wait_s),
        threshold=threshold,
        contact_level=data.get("contact_level"),
    )


def open_replay(path: Path) -> tuple[np.ndarray, SensorLayout]:
    """A recording folder's frames (memory-mapped, unvalidated: the controller checks each
    frame as it comes) and its layout."""
    if not path.is_dir():
        raise RecordingError(f"{path}: not a recording folder")
    meta = read_meta(path)
    if "layout" not in meta:
        raise RecordingError(f"{path / 'meta.json'}: no field 'layout'")
    layout = SensorLayout.from_dict(meta["layout"], source=f"{path / 'meta.json'} field 'layout'")
    if "fps" in meta:
        layout = layout.with_fps(float(meta["fps"]))
    try:
        frames = np.load(path / FRAMES_FILE, mmap_mode="r")
    except (OSError, ValueError) as exc:
        raise RecordingError(f"{path / FRAMES_FILE}: cannot read ({exc})") from None
    if frames.ndim != 3:
        raise RecordingError(
            f"{path / FRAMES_FILE}: expected frames [T, rows, cols], got {frames.shape}"
        )
    return frames, layout
