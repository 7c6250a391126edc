"""``manifest.json`` of an exported model: what it is, what it expects, how to verify it.

The manifest is the only file read before the model file is verified. It embeds the training
dataset's ``synth.json`` and the run's ``aggregate`` as they were.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Literal

from pydantic import Field, field_validator

from gripnet.schemas.base import Bool, FileModel, Int, NonNegative, Num, Part, Str
from gripnet.schemas.recording import LayoutModel
from gripnet.schemas.synth import SynthFile

MANIFEST_FILE = "manifest.json"
FORMAT = "gripnet-model/1"
# file format name -> file name inside an export folder
FILE_NAMES = {
    "joblib": "model.joblib",
    "torchscript": "model.ts",
    "torch.export": "model.pt2",
    "onnx": "model.onnx",
    "npz": "model.npz",
    "skops": "model.skops",
}
FileFormat = Literal["joblib", "torchscript", "torch.export", "onnx", "npz", "skops"]
Block = dict[str, Any]


class ModelFile(Part):
    file: Str
    sha256: Str
    bytes: Int = Field(None)

    @field_validator("file")
    @classmethod
    def _plain_name(cls, value: str) -> str:
        if Path(value).name != value:
            raise ValueError("must be a plain file name")
        return value


class ExportWindow(Part):
    k: Int
    stride: Int
    span: Int


class TrainingData(Part):
    """The data the exported model was fitted on (facts of the export's scope)."""

    dataset: Str = Field(None)
    worker: Str | None = Field(None)
    index_hash: Str = Field(None)
    frames_sha256: Str = Field(None)
    n_recordings: Int = Field(None)
    users: list[Str] = Field(None)
    objects: dict[str, Block] = Field(None)
    settings: list[Str] = Field(None)
    n_frames: Int = Field(None)
    n_train_samples: Int = Field(None)
    time_subsample: Int = Field(None)
    value_max: Num | None = Field(None)
    contact_level: Num | None = Field(None)
    synthetic: Bool = Field(None)
    synth: SynthFile | None = Field(None)


class ExportManifest(FileModel):
    schema_name = "export_manifest"

    format: Literal["gripnet-model/1"]
    model: Block
    files: dict[FileFormat, ModelFile] = Field(min_length=1)
    default_format: FileFormat
    layout: LayoutModel
    window: ExportWindow
    threshold: NonNegative
    threshold_rule: Block = Field(None)
    qualified: Bool = Field(None)
    qualified_reason: Str = Field(None)
    safety_gate: Block | None = Field(None)
    policy: Block = Field(None)
    class_names: list[Str]
    training_data: TrainingData
    split_hash: Str | None = Field(None)
    selection: Block = Field(None)
    validation: Block = Field(None)
    versions: dict[str, Str]
    created: Str
    schema_version: Literal[1] = 1
