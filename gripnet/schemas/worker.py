"""``worker.json``: the record that makes a registry folder an enrolled worker."""

from __future__ import annotations

from typing import Literal

from gripnet.schemas.base import FileModel, Str

WORKER_FILE = "worker.json"


class WorkerFile(FileModel):
    """Who the worker is and when they were enrolled (ISO 8601, UTC)."""

    schema_name = "worker"

    name: Str
    created: Str
    schema_version: Literal[1] = 1
