"""File schemas: files of the current format written before ``schema_version`` still load and
write back unchanged, bad files name the file and the field, and ``docs/schemas/`` is current.

``fixtures/schemas_v0/`` holds files as the writers wrote them before the schemas existed (a
tiny synthetic dataset, its location split, a two-model sweep, its report and export, one
enrolled worker), with the temporary folder they were written in replaced by ``/data``.
"""

from __future__ import annotations

import json
import runpy
from pathlib import Path

import pytest

from gripnet.data.splits import load_split, save_split
from gripnet.errors import GripnetError, ModelLoadError, RecordingError, SplitError
from gripnet.recording import read_meta, update_meta
from gripnet.schemas import FILE_SCHEMAS, json_schema_text
from gripnet.schemas.export import ExportManifest
from gripnet.schemas.metrics import AT_05, MetricsFile
from gripnet.schemas.recording import RecordingMeta
from gripnet.schemas.split import SplitFile
from gripnet.schemas.synth import SynthFile
from gripnet.schemas.winner import WinnerFile
from gripnet.schemas.worker import WorkerFile

ROOT = Path(__file__).resolve().parent.parent
OLD = Path(__file__).parent / "fixtures" / "schemas_v0"
# file -> (schema, written with sorted keys)
OLD_FILES = {
    "meta.json": (RecordingMeta, False),
    "split_location.json": (SplitFile, True),
    "synth.json": (SynthFile, False),
    "metrics.json": (MetricsFile, False),
    "winner.json": (WinnerFile, False),
    "manifest.json": (ExportManifest, False),
    "worker.json": (WorkerFile, False),
}


def test_every_schema_has_an_old_file_here():
    assert {m for m, _ in OLD_FILES.values()} == set(FILE_SCHEMAS)


@pytest.mark.parametrize("name", sorted(OLD_FILES))
def test_files_from_before_schema_version_load_and_write_back_unchanged(name, tmp_path):
    model, sort_keys = OLD_FILES[name]
    path = OLD / name
    text = path.read_text(encoding="utf-8")
    m = model.read(path, GripnetError)
    assert m.schema_version == 1  # meta.json says so; the others have none: the default
    indent = 1 if sort_keys else 2
    assert json.dumps(m.dump(), indent=indent, sort_keys=sort_keys) + "\n" == text
    # what a writer writes now: the same content plus the version
    built = model.build(json.loads(text), name, GripnetError)
    out = built.write(tmp_path / name, indent=indent, sort_keys=sort_keys)
    again, before = json.loads(out.read_text(encoding="utf-8")), json.loads(text)
    assert again.pop("schema_version") == 1
    before.pop("schema_version", None)  # meta.json had it already
    assert again == before


def test_an_old_split_file_keeps_its_hash(tmp_path):
    old = load_split(OLD / "split_location.json")
    assert old.hash == old.compute_hash()
    saved = json.loads(save_split(old, tmp_path / "s.json").read_text())
    assert saved["schema_version"] == 1 and saved["hash"] == old.hash
    assert load_split(tmp_path / "s.json").hash == old.hash


def test_an_old_meta_json_loads_and_updates(tmp_path):
    folder = tmp_path / "rec"
    folder.mkdir()
    (folder / "meta.json").write_text((OLD / "meta.json").read_text())
    assert read_meta(folder)["user"] == "u1"
    update_meta(folder, {"events": {"command_s": 15.0}})
    meta = json.loads((folder / "meta.json").read_text())
    assert meta["events"]["command_s"] == 15.0 and meta["schema_version"] == 1


def _bad(name: str, edit) -> dict:
    data = json.loads((OLD / name).read_text())
    edit(data)
    return data


@pytest.mark.parametrize(
    "name, model, edit, message",
    [
        (
            "meta.json",
            RecordingMeta,
            lambda d: d["events"].update(command_s="soon"),
            r"field 'events.command_s' must be a number, got 'soon'",
        ),
        (
            "meta.json",
            RecordingMeta,
            lambda d: d.update(colour="red"),
            r"unknown field 'colour'",
        ),
        ("meta.json", RecordingMeta, lambda d: d.pop("layout"), r"missing field 'layout'"),
        (
            "meta.json",
            RecordingMeta,
            lambda d: d["layout"]["mask"].append("012"),
            r"field 'layout.mask' must be equal-length strings of 0/1",
        ),
        (
            "split_location.json",
            SplitFile,
            lambda d: d["folds"][0].update(train="u1"),
            r"field 'folds.0.train' must be a list, got 'u1'",
        ),
        (
            "synth.json",
            SynthFile,
            lambda d: d["generator"].update(seed="0"),
            r"field 'generator.seed' must be a whole number, got '0'",
        ),
        (
            "metrics.json",
            MetricsFile,
            lambda d: d["folds"][1].update(n_test=1.5),
            r"field 'folds.1.n_test' must be a whole number, got 1.5",
        ),
        (
            "winner.json",
            WinnerFile,
            lambda d: d["winner"].pop("run_dir"),
            r"missing field 'winner.run_dir'",
        ),
        (
            "manifest.json",
            ExportManifest,
            lambda d: d["files"]["onnx"].update(file="../x.onnx"),
            r"field 'files.onnx.file' must be a plain file name",
        ),
        (
            "manifest.json",
            ExportManifest,
            lambda d: d.update(threshold=-0.1),
            r"field 'threshold' must be a number >= 0, got -0.1",
        ),
        (
            "worker.json",
            WorkerFile,
            lambda d: d.update(schema_version=2),
            r"field 'schema_version' must be 1, got 2",
        ),
    ],
)
def test_bad_files_name_the_file_and_the_field(tmp_path, name, model, edit, message):
    path = tmp_path / name
    path.write_text(json.dumps(_bad(name, edit)))
    with pytest.raises(GripnetError, match=rf"^{path}: {message}"):
        model.read(path, GripnetError)


def test_readers_raise_their_own_error_types(tmp_path):
    from gripnet.deploy.manifest import read_manifest

    (tmp_path / "manifest.json").write_text(json.dumps({"format": "gripnet-model/1"}))
    with pytest.raises(ModelLoadError, match=r"manifest.json: missing field 'model'"):
        read_manifest(tmp_path)
    (tmp_path / "s.json").write_text(json.dumps({"format": "gripnet.split", "version": 2}))
    with pytest.raises(SplitError, match=r"s.json: split format version 2 is not supported"):
        load_split(tmp_path / "s.json")
    rec = tmp_path / "rec"
    rec.mkdir()
    (rec / "meta.json").write_text(json.dumps(_bad("meta.json", lambda d: d.update(location=-1))))
    with pytest.raises(RecordingError, match=r"meta.json: field 'location' must be >= 0, got -1"):
        read_meta(rec)


def test_the_at_05_key_is_the_metrics_schemas():
    metrics = json.loads((OLD / "metrics.json").read_text())
    assert AT_05 in metrics["folds"][0] and f"release_{AT_05}" in metrics["aggregate"]


def test_committed_json_schemas_are_current(tmp_path):
    # the script's own function, run on this checkout's models, into a fresh folder
    runpy.run_path(str(ROOT / "scripts" / "gen_schemas.py"))["generate"](tmp_path)
    committed = ROOT / "docs" / "schemas"
    fresh = {p.name: p.read_text() for p in tmp_path.glob("*.schema.json")}
    assert fresh == {p.name: p.read_text() for p in committed.glob("*.schema.json")}, (
        "docs/schemas/ is out of date: run `python scripts/gen_schemas.py`"
    )
    assert set(fresh) == {f"{m.schema_name}.schema.json" for m in FILE_SCHEMAS}
    for m in FILE_SCHEMAS:
        assert json_schema_text(m) == fresh[f"{m.schema_name}.schema.json"]
        assert json.loads(fresh[f"{m.schema_name}.schema.json"])["additionalProperties"] is False
