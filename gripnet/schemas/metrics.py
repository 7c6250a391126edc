"""``metrics.json`` of a training run (``gripnet-train``): what the run was, per-fold results
and their aggregate.

The top level and each fold row are typed; the nested result blocks (classification metrics,
release summaries, event outcomes) stay JSON objects whose keys are the constants below and the
metric names of :mod:`gripnet.evaluation.metrics`. Every field but ``model`` and ``split`` may
be absent: the report reads runs written before some of them existed.
"""

from __future__ import annotations

from typing import Any, Literal

from pydantic import Field

from gripnet.schemas.base import Bool, FileModel, Int, Num, Part, Str
from gripnet.schemas.split import GroupValue, SkippedModel

METRICS_FILE = "metrics.json"
# The two operating points every result is given at: the paper's fixed threshold 0.5 and the
# threshold capped to the early-release limit. These names are keys of metrics.json,
# winner.json, the report and the search objective.
AT_05 = "at_0.5"
CAPPED = "capped"
OPERATING_POINTS = (AT_05, CAPPED)
RELEASE_AT_05 = f"release_{AT_05}"
EVENTS_AT_05 = f"events_{AT_05}"

Block = dict[str, Any]


class Window(Part):
    k: Int
    stride: Int


class FoldRow(Part):
    """One test fold's results (``per_user``: the same per user of the fold)."""

    model_config = {"populate_by_name": True}

    fold: Int
    name: Str
    held_out: GroupValue | None = Field(None)
    n_train: Int = Field(None)
    n_val: Int = Field(None)
    n_test: Int = Field(None)
    threshold_capped: Num | None = Field(None)
    calibration: Block = Field(None)
    calibration_time_s: Num | None = Field(None)
    train_time_s: Num | None = Field(None)
    epochs: Int | None = Field(None)
    best_val_loss: Num | None = Field(None)
    stopped_early: Bool | None = Field(None)
    at_05: Block = Field(None, alias=AT_05)
    capped: Block = Field(None)
    inference_ms_per_frame: Num | None = Field(None)
    per_user: dict[str, Block] = Field(None)
    release: Block = Field(None)
    release_at_05: Block = Field(None, alias=RELEASE_AT_05)
    events: Block = Field(None)
    excluded_from_timing: list[Str] = Field(None)


class MetricsFile(FileModel):
    schema_name = "metrics"
    model_config = {"populate_by_name": True}

    model: Str
    model_kind: Str = Field(None)
    split: Str
    split_hash: Str = Field(None)
    dataset_hash: Str = Field(None)
    dataset: Str = Field(None)
    synthetic: Bool = Field(None)
    seed: Int = Field(None)
    window: Window = Field(None)
    max_early_release: Num = Field(None)
    gate: Str = Field(None)
    policy: Block = Field(None)
    eval: Block = Field(None)
    fold_names: list[Str] = Field(None)
    folds: list[FoldRow] = Field(None)
    # Metric name -> mean over folds, and the blocks ``capped``, ``std``, ``release``,
    # ``events`` ... (RELEASE_AT_05, EVENTS_AT_05) beside them.
    aggregate: Block = Field(None)
    per_user: dict[str, Block] = Field(None)
    skipped_groups: list[SkippedModel] = Field(None)
    versions: dict[str, Str] = Field(None)
    schema_version: Literal[1] = 1
