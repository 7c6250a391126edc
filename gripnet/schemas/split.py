"""Split files (``DATASET/splits/*.json``): folds, per-recording fold codes, skipped groups and
the content hash that every result row records.

The hash covers everything but itself and ``schema_version`` (the version says how the file is
written, not which split it holds), so files from before the field keep their hashes.
"""

from __future__ import annotations

from typing import Any, Literal

from pydantic import Field, model_validator

from gripnet.schemas.base import FileModel, Int, Num, Part, Str, omitted

SPLIT_FORMAT = "gripnet.split"
SPLIT_VERSION = 1
SplitKind = Literal["known", "known_blocked", "location", "gesture", "user", "object", "group"]
# A group value as a manifest column holds it: a name or a location index.
GroupValue = Str | Int


class FoldModel(Part):
    """One fold; recording-level folds also list their train and test recordings."""

    index: Int
    name: Str
    held_out: GroupValue | None = omitted()
    within: dict[str, GroupValue] = omitted()
    train: list[Str] = omitted()
    test: list[Str] = omitted()


class SkippedModel(Part):
    group: dict[str, GroupValue]
    recordings: list[Str]
    reason: Str


class RecordingCodesModel(Part):
    """A recording's frame count; for frame-level kinds the fold code of each labelled frame
    from ``offset`` on (``0-9a-z``, ``-`` for none)."""

    n_frames: Int = Field(ge=0)
    offset: Int = omitted(ge=0)
    codes: Str = omitted(pattern=r"^[0-9a-z-]*$")


class SplitDataset(Part):
    """The dataset the split was made for (its content hash) and its sensor facts."""

    hash: Str
    fps: Num = omitted()
    layout: Str = omitted()
    mask_sha256: Str = omitted()
    n_recordings: Int = omitted()


class SplitFile(FileModel):
    # Written with sorted keys: the declaration order here does not show in the file.
    schema_name = "split"

    format: Literal["gripnet.split"]
    version: Literal[1]
    kind: SplitKind
    level: Literal["frame", "recording"]
    seed: Int | None
    params: dict[str, Any]
    dataset: SplitDataset
    folds: list[FoldModel]
    skipped: list[SkippedModel]
    recordings: dict[str, RecordingCodesModel]
    hash: Str = omitted()
    schema_version: Literal[1] = 1

    @model_validator(mode="before")
    @classmethod
    def _a_split_file(cls, data: Any) -> Any:
        # Say what the file is not before listing what it lacks.
        if isinstance(data, dict):
            if data.get("format") != SPLIT_FORMAT:
                raise ValueError(
                    f"not a gripnet split file (field 'format' is {data.get('format')!r})"
                )
            if data.get("version") != SPLIT_VERSION:
                raise ValueError(
                    f"split format version {data.get('version')!r} is not supported (this "
                    f"gripnet reads version {SPLIT_VERSION}); recompute the split"
                )
        return data

    @model_validator(mode="after")
    def _folds_in_order(self) -> SplitFile:
        if [f.index for f in self.folds] != list(range(len(self.folds))):
            raise ValueError(f"fold indices must be 0..{len(self.folds) - 1} in order")
        return self
