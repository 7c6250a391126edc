"""One typed schema per JSON file that gripnet writes and reads.

Each file's model lives in one module here and is used by the file's writer (which checks what
it writes) and its readers (which check what they read); ``scripts/gen_schemas.py`` writes their
JSON Schemas into ``docs/schemas/``. The models import nothing above :mod:`gripnet.catalog`, so
every layer may use them.
"""

from __future__ import annotations

import json
from typing import Any

from gripnet.schemas.base import FileModel, ListFile
from gripnet.schemas.curves import CurveFile
from gripnet.schemas.export import ExportManifest
from gripnet.schemas.labeling import LabelingFile
from gripnet.schemas.metrics import MetricsFile
from gripnet.schemas.recording import RecordingMeta
from gripnet.schemas.run import CalibrationFile, ReleaseTimingFile, SavedModelFile
from gripnet.schemas.simulate import SimulationFile
from gripnet.schemas.split import SplitFile
from gripnet.schemas.synth import SynthFile
from gripnet.schemas.winner import WinnerFile
from gripnet.schemas.worker import TrainSummary, WorkerFile

#: A file's schema: an object with ``schema_version``, or a bare list of rows.
Schema = type[FileModel] | type[ListFile[Any]]

#: Every file schema, each documented as ``docs/schemas/<schema_name>.schema.json``.
FILE_SCHEMAS: tuple[Schema, ...] = (
    RecordingMeta,
    LabelingFile,
    SplitFile,
    SynthFile,
    MetricsFile,
    ReleaseTimingFile,
    CalibrationFile,
    SavedModelFile,
    CurveFile,
    WinnerFile,
    ExportManifest,
    SimulationFile,
    WorkerFile,
    TrainSummary,
)


def json_schema_text(model: Schema) -> str:
    """``model``'s JSON Schema as the committed file holds it (sorted keys, 2-space indent)."""
    schema: dict[str, Any] = model.model_json_schema(by_alias=True)
    return json.dumps(schema, indent=2, sort_keys=True, ensure_ascii=True) + "\n"


__all__ = ["FILE_SCHEMAS", "FileModel", "ListFile", "Schema", "json_schema_text"]
