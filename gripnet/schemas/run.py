"""The files of a training run's folder beside ``metrics.json``: ``release_timing.json``,
``calibration.json`` and the ``models/foldN.json`` sidecars of ``save_models=true``.

``release_timing.json`` and ``calibration.json`` are JSON lists of row objects, and stay lists:
the report and older sweeps read them as lists, so their bytes do not change. A list cannot
carry ``schema_version``; they are :class:`~gripnet.schemas.base.ListFile` schemas, version 1 by
being lists, with every row typed and unknown row keys refused. The ``foldN.json`` sidecar is an
object and carries ``schema_version`` like every other object file.

Rows of runs from before the per-handover gate (no ``ready_s``, ``event``, ``fold_name``) still
read: only the fields every version wrote are required.
"""

from __future__ import annotations

from typing import Any, Literal

from pydantic import Field

from gripnet.schemas.base import FileModel, Int, ListFile, Num, Part, Str, omitted
from gripnet.schemas.metrics import AT_05

RELEASE_TIMING_FILE = "release_timing.json"
CALIBRATION_FILE = "calibration.json"
MODELS_DIR = "models"  # inside a run folder: foldN.joblib / foldN.pt with foldN.json beside

# gripnet.evaluation.timing.OUTCOMES and gripnet.evaluation.events.EVENT_OUTCOMES (a test
# checks that they agree; importing them here would pull the evaluation layer into schemas).
Outcome = Literal["unsafe_early", "safe_early", "on_time", "late", "never"]
Event = Literal["success", "early", "late", "no_release"]
Seconds = Num | None  # null: no release, or no event to measure from


class Replay(Part):
    """One recording replayed through the release policy at one threshold
    (:class:`gripnet.evaluation.timing.ReleaseTiming`)."""

    predicted_s: Seconds
    minus_release_s: Seconds
    minus_contact_s: Seconds
    outcome: Outcome
    event: Event | None = omitted()


class ReleaseTimingRow(Part):
    """One test recording of a fold: its replay at the fold's capped threshold (the deployed
    operating point) and, under ``at_0.5``, at 0.5."""

    model_config = {"populate_by_name": True}

    fold: Int
    recording: Str
    user: Str
    threshold: Num = omitted()
    ready_s: Seconds = omitted()
    predicted_s: Seconds
    minus_release_s: Seconds
    minus_contact_s: Seconds
    outcome: Outcome
    event: Event | None = omitted()
    at_05: Replay = omitted(alias=AT_05)
    fold_name: Str = omitted()


class ReleaseTimingFile(ListFile[ReleaseTimingRow]):
    """``release_timing.json``: one row per replayed test recording, folds in order."""

    schema_name = "release_timing"


class CalibrationRow(Part):
    """One calibration replay of a fold's training side: the lowest threshold at which it
    would not have released early (null: early at every threshold)."""

    fold: Int
    recording: Str
    inner_fold: Str
    early_threshold: Num | None


class CalibrationFile(ListFile[CalibrationRow]):
    """``calibration.json``: the replays that chose each fold's capped threshold."""

    schema_name = "calibration"


class SavedSpec(Part):
    """The :class:`gripnet.models.registry.ModelSpec` the fold's model was built from."""

    name: Str
    kind: Literal["sklearn", "torch"]
    params: dict[str, Any]
    k: Int = Field(ge=1)
    stride: Int = Field(ge=1)
    optim: dict[str, Any]
    # what builds the model and its optimiser (``_target_`` configs); older files lack them
    target: Str = omitted()
    optimizer: dict[str, Any] = omitted()


class SavedModelFile(FileModel):
    """``models/foldN.json``: what the fitted model beside it (``foldN.joblib`` or
    ``foldN.pt``, a state dict) is and the seed it was fitted with."""

    schema_name = "saved_model"

    spec: SavedSpec
    seed: Int
    schema_version: Literal[1] = 1
