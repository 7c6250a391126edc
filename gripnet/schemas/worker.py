"""A worker registry's files: ``worker.json``, the record that makes a registry folder an
enrolled worker, and ``runs/vN/summary.json``, what each ``gripnet worker train`` chose."""

from __future__ import annotations

from typing import Literal

from gripnet.schemas.base import Bool, FileModel, Int, Num, Part, Str

WORKER_FILE = "worker.json"


class WorkerFile(FileModel):
    """Who the worker is and when they were enrolled (ISO 8601, UTC)."""

    schema_name = "worker"

    name: Str
    created: Str
    schema_version: Literal[1] = 1


SUMMARY_FILE = "summary.json"  # REGISTRY/NAME/runs/vN/summary.json


class CandidateScore(Part):
    """One candidate model's validation on the worker's unseen grip locations: the
    per-handover gate and the frame accuracy at the capped threshold (rates in [0, 1])."""

    model: Str
    qualifies: Bool
    why: Str
    location_handovers: Int
    location_success: Num
    location_early_release: Num
    location_early_upper95: Num
    location_worst_fold_early: Num
    location_no_release: Num
    location_late: Num
    location_accuracy: Num


class TrainSummary(FileModel):
    """``runs/vN/summary.json`` of ``gripnet worker train``: which model became ``vN`` and
    why, what ``latest`` points at afterwards, and where the validation runs are."""

    schema_name = "worker_summary"

    version: Str
    model: Str
    why: Str
    qualified: Bool
    warning: Str | None
    latest: Str | None  # the version live after this training (an earlier one if vN broke the cap)
    cap: Num
    candidates: list[CandidateScore]
    splits: list[Literal["location", "gesture"]]
    advice: list[Str]
    n_recordings: Int
    threshold: Num
    runs: dict[str, Str]  # "model/split" -> the run folder
    schema_version: Literal[1] = 1
