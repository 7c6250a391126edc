"""Worker names and model versions are checked: nothing a user types can point a worker's
folder or its ``models/latest`` outside the registry."""

from __future__ import annotations

import json
import os

import pytest

import gripnet.deploy
from gripnet.cli import main
from gripnet.workers.registry import Registry, WorkerError

BAD_NAMES = ["", ".", "..", "../x", "a/b", "/abs", "-x", ".hidden", "a b", "x" * 65]
BAD_VERSIONS = ["", "latest", "v0", "v01", "V1", "1", "v1/..", "../v1", "../../outside", "ABS"]


def _with_versions(tmp_path, *versions):
    reg = Registry(tmp_path / "workers")
    w = reg.new("ana")
    for v in versions:
        (w.models / v).mkdir()
        (w.models / v / "manifest.json").write_text("{}")
    return reg, w


@pytest.mark.parametrize("name", BAD_NAMES)
def test_only_plain_worker_names(tmp_path, name):
    reg = Registry(tmp_path / "workers")
    with pytest.raises(WorkerError, match="worker name .*letters, digits"):
        reg.new(name)
    with pytest.raises(WorkerError, match="worker name .*letters, digits"):
        reg.get(name)


def test_get_cannot_reach_a_worker_outside_the_registry(tmp_path):
    reg = Registry(tmp_path / "workers")
    reg.new("ana")
    (tmp_path / "worker.json").write_text('{"name": "outside"}')  # the registry's parent
    with pytest.raises(WorkerError, match="worker name '..'"):
        reg.get("..")
    assert [w.name for w in reg.workers()] == ["ana"]
    assert main(["-q", "worker", "--registry", str(reg.root), "list"]) == 0


@pytest.mark.parametrize("version", BAD_VERSIONS)
def test_latest_only_points_at_an_existing_version(tmp_path, version):
    _, w = _with_versions(tmp_path, "v1")
    w.set_latest("v1")
    for other in BAD_VERSIONS:  # each of them holds an export's manifest.json
        folder = tmp_path / "abs" if other == "ABS" else w.models / other
        if other != "latest":
            folder.mkdir(parents=True, exist_ok=True)
            (folder / "manifest.json").write_text("{}")
    if version == "ABS":
        version = str(tmp_path / "abs")
    with pytest.raises(WorkerError, match="model version|no model"):
        w.set_latest(version)
    assert os.readlink(w.models / "latest") == "v1" and w.latest() == "v1"


def test_missing_and_symlinked_versions_are_refused(tmp_path):
    _, w = _with_versions(tmp_path, "v1")
    with pytest.raises(WorkerError, match=r"no model v2 \(have v1\)"):
        w.set_latest("v2")
    outside = tmp_path / "elsewhere"
    outside.mkdir()
    (outside / "manifest.json").write_text("{}")
    (w.models / "v3").symlink_to(outside)  # a version folder that leads out of the registry
    assert w.versions() == ["v1"]
    with pytest.raises(WorkerError, match="no model v3"):
        w.set_latest("v3")
    assert w.latest() is None


def test_a_latest_edited_to_point_outside_is_reported(tmp_path, capsys):
    reg, w = _with_versions(tmp_path, "v1")
    (w.models / "latest").symlink_to("../../elsewhere")
    with pytest.raises(WorkerError, match="points at '../../elsewhere', not at a model version"):
        w.latest()
    assert main(["-q", "worker", "--registry", str(reg.root), "list"]) == 0
    assert "broken" in capsys.readouterr().out


@pytest.mark.parametrize("version", ["../../outside", "v1/../../outside", "latest", "v7"])
def test_rollback_refuses_anything_but_an_existing_version(tmp_path, monkeypatch, capsys, version):
    reg, w = _with_versions(tmp_path, "v1", "v2")
    w.set_latest("v2")
    outside = tmp_path / "outside"
    outside.mkdir()
    (outside / "manifest.json").write_text(json.dumps({"format": "a loadable export"}))
    loaded = []
    # Stands in for a real export: the check must come before anything is loaded or linked.
    monkeypatch.setattr(gripnet.deploy, "load_classifier", lambda path: loaded.append(path))
    assert main(["-q", "worker", "--registry", str(reg.root), "rollback", "ana", version]) == 2
    assert "ana" in capsys.readouterr().err
    assert loaded == [] and w.latest() == "v2"
    assert main(["-q", "worker", "--registry", str(reg.root), "rollback", "ana", "v1"]) == 0
    assert loaded == [w.models / "v1"] and w.latest() == "v1"
