"""A dataset folder: ``manifest.csv`` (one row per recording) beside the recording folders."""

from __future__ import annotations

import csv
import io
import os
import shutil
from collections.abc import Iterator
from dataclasses import asdict, dataclass, fields
from pathlib import Path
from typing import Any

from gripnet.atomic import write_text_atomic
from gripnet.catalog import GripSetting
from gripnet.errors import DatasetError, RecordingError
from gripnet.recording import (
    MANIFEST_COLUMNS,
    Recording,
    load_recording,
    read_meta,
    save_recording,
)

MANIFEST_FILE = "manifest.csv"


@dataclass(frozen=True)
class ManifestRow:
    id: str
    user: str
    object: str
    mass_kg: float
    location: int
    gesture: str
    orientation: str
    hand_relation: str
    n_frames: int
    fps: float
    path: str  # relative to the dataset folder
    # Columns beyond the standard ones (meta.json's ``columns``: session, site, glove, ...),
    # sorted by name; any of them can group a split (``split=group split.column=NAME``).
    extra: tuple[tuple[str, str], ...] = ()

    def value(self, column: str) -> str | None:
        """An extra column's value, ``None`` when this recording has none."""
        return dict(self.extra).get(column)

    @property
    def setting(self) -> str:
        """The Table 2 gesture setting this recording was made in."""
        return GripSetting(self.orientation, self.hand_relation, self.gesture).name

    @classmethod
    def from_meta(cls, rec_id: str, meta: dict[str, Any], path: str) -> ManifestRow:
        return cls(
            id=rec_id,
            user=meta["user"],
            object=meta["object"],
            mass_kg=float(meta["mass_kg"]),
            location=int(meta["location"]),
            gesture=meta["gesture"],
            orientation=meta["orientation"],
            hand_relation=meta["hand_relation"],
            n_frames=int(meta["n_frames"]),
            fps=float(meta["fps"]),
            path=path,
            extra=tuple(sorted((str(k), str(v)) for k, v in (meta.get("columns") or {}).items())),
        )


_CONVERT = {f.name: f.type for f in fields(ManifestRow)}


def _parse_row(
    raw: dict[str, str], line: int, source: str, extra_cols: tuple[str, ...] = ()
) -> ManifestRow:
    values: dict[str, Any] = {}
    for col in MANIFEST_COLUMNS:
        text = (raw.get(col) or "").strip()
        if not text:
            raise DatasetError(f"{source} line {line}: column {col!r} is empty")
        kind = _CONVERT[col]
        try:
            values[col] = int(text) if kind == "int" else float(text) if kind == "float" else text
        except ValueError:
            raise DatasetError(
                f"{source} line {line}: column {col!r} must be {kind}, got {text!r}"
            ) from None
    extra = tuple((c, (raw.get(c) or "").strip()) for c in extra_cols)
    return ManifestRow(**values, extra=tuple((c, v) for c, v in extra if v))


class DatasetFolder:
    """A folder of recordings indexed by ``manifest.csv``.

    The manifest is the dataset's table of contents; each row's ``path`` points at a recording
    folder relative to the dataset root. Rows are kept sorted by id so that the same recordings
    always give the same manifest (and the same split hashes).
    """

    def __init__(self, root: str | os.PathLike[str]) -> None:
        self.root = Path(root)
        self._rows: list[ManifestRow] | None = None

    @classmethod
    def create(cls, root: str | os.PathLike[str], *, exist_ok: bool = False) -> DatasetFolder:
        root = Path(root)
        if (root / MANIFEST_FILE).exists() and not exist_ok:
            raise DatasetError(f"{root}: already holds a dataset ({MANIFEST_FILE} exists)")
        root.mkdir(parents=True, exist_ok=True)
        ds = cls(root)
        if not (root / MANIFEST_FILE).exists():
            ds._write_manifest([])
        return ds

    @property
    def manifest_path(self) -> Path:
        return self.root / MANIFEST_FILE

    @property
    def rows(self) -> list[ManifestRow]:
        if self._rows is None:
            self._rows = self._read_manifest()
        return self._rows

    def __len__(self) -> int:
        return len(self.rows)

    def __iter__(self) -> Iterator[ManifestRow]:
        return iter(self.rows)

    def row(self, rec_id: str) -> ManifestRow:
        for r in self.rows:
            if r.id == rec_id:
                return r
        raise DatasetError(f"{self.manifest_path}: no recording with id {rec_id!r}")

    def recording_dir(self, row: ManifestRow | str) -> Path:
        row = self.row(row) if isinstance(row, str) else row
        return self.root / row.path

    def load(self, row: ManifestRow | str, **kwargs: Any) -> Recording:
        return load_recording(self.recording_dir(row), **kwargs)

    def meta(self, row: ManifestRow | str) -> dict[str, Any]:
        return read_meta(self.recording_dir(row))

    def _read_manifest(self) -> list[ManifestRow]:
        path = self.manifest_path
        if not self.root.is_dir():
            raise DatasetError(f"{self.root}: dataset folder does not exist")
        if not path.is_file():
            raise DatasetError(f"{path}: missing file (a dataset folder needs {MANIFEST_FILE})")
        source = str(path)
        with open(path, newline="", encoding="utf-8") as fh:
            reader = csv.DictReader(fh)
            header = reader.fieldnames or []
            missing = [c for c in MANIFEST_COLUMNS if c not in header]
            if missing:
                raise DatasetError(f"{source} line 1: missing column(s) {', '.join(missing)}")
            rows: list[ManifestRow] = []
            seen: dict[str, int] = {}
            extra_cols = tuple(sorted(c for c in header if c not in MANIFEST_COLUMNS and c))
            for raw in reader:
                line = reader.line_num
                row = _parse_row(raw, line, source, extra_cols)
                if row.id in seen:
                    raise DatasetError(
                        f"{source} line {line}: id {row.id!r} already used on line {seen[row.id]}"
                    )
                seen[row.id] = line
                if not (self.root / row.path).is_dir():
                    raise DatasetError(
                        f"{source} line {line}: recording folder {row.path!r} does not exist"
                    )
                rows.append(row)
        return rows

    def _write_manifest(self, rows: list[ManifestRow]) -> None:
        rows = sorted(rows, key=lambda r: r.id)
        extra_cols = sorted({c for r in rows for c, _ in r.extra})
        buf = io.StringIO()
        writer = csv.DictWriter(
            buf, fieldnames=[*MANIFEST_COLUMNS, *extra_cols], lineterminator="\n"
        )
        writer.writeheader()
        for r in rows:
            d = asdict(r)
            writer.writerow({**{c: d[c] for c in MANIFEST_COLUMNS}, **dict(r.extra)})
        write_text_atomic(self.manifest_path, buf.getvalue())
        self._rows = rows

    def add(self, recording: Recording, rec_id: str, *, overwrite: bool = False) -> ManifestRow:
        """Save ``recording`` as ``root/rec_id`` and list it in the manifest."""
        if not rec_id or "/" in rec_id or rec_id.startswith("."):
            raise DatasetError(f"invalid recording id {rec_id!r}: use a plain folder name")
        existing = [r for r in self.rows if r.id != rec_id]
        if len(existing) != len(self.rows) and not overwrite:
            raise DatasetError(f"{self.manifest_path}: recording {rec_id!r} already exists")
        folder = save_recording(recording, self.root / rec_id, overwrite=overwrite)
        row = ManifestRow.from_meta(rec_id, recording.full_meta(), folder.name)
        self._write_manifest([*existing, row])
        return row

    def remove(self, rec_id: str) -> None:
        """Drop ``rec_id`` from the manifest (atomically), then delete its folder."""
        row = self.row(rec_id)
        self._write_manifest([r for r in self.rows if r.id != rec_id])
        shutil.rmtree(self.recording_dir(row), ignore_errors=True)

    def refresh_row(self, rec_id: str) -> ManifestRow:
        """Re-read one recording's meta.json into its manifest row (after an edit)."""
        old = self.row(rec_id)
        meta = self.meta(old)
        new = ManifestRow.from_meta(rec_id, meta, old.path)
        self._write_manifest([new if r.id == rec_id else r for r in self.rows])
        return new

    @classmethod
    def rebuild(cls, root: str | os.PathLike[str]) -> DatasetFolder:
        """Write a manifest from the ``meta.json`` of every recording folder under ``root``."""
        root = Path(root)
        rows = []
        for meta_path in sorted(root.glob("*/meta.json")):
            folder = meta_path.parent
            if folder.name.startswith("."):
                continue
            try:
                meta = read_meta(folder)
            except RecordingError as exc:
                raise DatasetError(str(exc)) from None
            rows.append(ManifestRow.from_meta(folder.name, meta, folder.name))
        ds = cls(root)
        ds._write_manifest(rows)
        return ds
