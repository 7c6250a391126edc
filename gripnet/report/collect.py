"""Find the runs of a sweep folder and check that they may be compared at all.

A comparison of models is only fair when every model read the same split of the same data
(DESIGN.md, "Identical splits"). :func:`collect` reads every ``metrics.json`` under a folder
(recursively, so a folder of several sweeps works too), lists every run folder that has no
``metrics.json`` (a crashed or unfinished job) instead of skipping it silently, and picks up the
optional curve files of other experiments (``guess_ratio.json``, ``demo_length.json``).
:func:`check_comparable` refuses a sweep whose runs of one split kind used different split or
dataset hashes.
"""

from __future__ import annotations

import csv
import math
import os
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from gripnet.atomic import (
    read_json,
    write_text_atomic,  # noqa: F401  (re-exported for the report modules)
)
from gripnet.errors import GripnetError
from gripnet.schemas.curves import CURVE_FILES, DEMO_LENGTH_FILE, GUESS_RATIO_FILE, CurveFile
from gripnet.schemas.metrics import METRICS_FILE, MetricsFile
from gripnet.schemas.run import RELEASE_TIMING_FILE, ReleaseTimingFile

PREDICTIONS_FILE = "predictions.csv"
CONFIG_FILE = "config.yaml"
MULTIRUN_FILE = "multirun.yaml"

#: Split kinds in the order tables list them: the paper's unseen settings first.
SPLIT_ORDER = ("location", "gesture", "known", "known_blocked", "user", "object")

#: Overrides that name the row and column of the comparison, not a model variant.
_NON_VARIANT_KEYS = ("model", "split", "logger", "trainer.progress_bar")


class ReportError(GripnetError, ValueError):
    """A sweep cannot be reported: no run, runs that used different splits, a bad file."""


def split_sort_key(kind: str) -> tuple[int, str]:
    """Sort key putting the paper's split kinds first, in the paper's order."""
    return (SPLIT_ORDER.index(kind) if kind in SPLIT_ORDER else len(SPLIT_ORDER), kind)


def _read_yaml(path: Path) -> Any:
    if not path.is_file():
        return None
    from omegaconf import OmegaConf

    try:
        return OmegaConf.to_container(OmegaConf.load(path), resolve=False)
    except Exception:  # a broken config must not hide the metrics; the report says so
        return None


_UNREAD = object()


@dataclass
class Run:
    """One finished ``gripnet-train`` run: its folder, ``metrics.json`` and what travels with it.

    ``label`` names the model variant in the tables: the model name, plus the overrides that
    tell runs of one model and split apart where a sweep varied hyperparameters.
    """

    dir: Path
    metrics: dict[str, Any]
    rel: str
    overrides: list[str] = field(default_factory=list)
    config: dict[str, Any] | None = None
    label: str = ""
    _timing: Any = field(default=None, repr=False, compare=False)

    def __post_init__(self) -> None:
        self._timing = _UNREAD

    @property
    def model(self) -> str:
        return str(self.metrics.get("model"))

    @property
    def split(self) -> str:
        return str(self.metrics.get("split"))

    @property
    def split_hash(self) -> str:
        return str(self.metrics.get("split_hash"))

    @property
    def dataset_hash(self) -> str:
        return str(self.metrics.get("dataset_hash"))

    @property
    def synthetic(self) -> bool:
        return bool(self.metrics.get("synthetic"))

    @property
    def cap(self) -> float | None:
        v = self.metrics.get("max_early_release")
        return None if v is None else float(v)

    @property
    def folds(self) -> list[dict[str, Any]]:
        return list(self.metrics.get("folds") or [])

    @property
    def dataset_path(self) -> Path | None:
        """The dataset folder the run read (``metrics.json``'s ``dataset``, else ``data.path``)."""
        path = self.metrics.get("dataset")
        if not path and self.config:
            path = (self.config.get("data") or {}).get("path")
        return Path(path) if path else None

    def release_timing(self) -> list[dict[str, Any]] | None:
        """Rows of ``release_timing.json`` (one per test recording), or None without the file.

        Read once per run: several tables and the traces use them.
        """
        if self._timing is not _UNREAD:
            return self._timing
        path = self.dir / RELEASE_TIMING_FILE
        rows = ReleaseTimingFile.read(path, ReportError).dump() if path.is_file() else None
        self._timing = rows
        return rows

    def predictions(self, recordings: Iterable[str] | None = None) -> dict[str, dict[str, list]]:
        """Per recording: lists ``fold``, ``time_s``, ``label``, ``p_release`` from predictions.csv.

        ``recordings`` keeps only those (the file of a full dataset holds millions of rows and
        the traces need a few recordings).
        """
        path = self.dir / PREDICTIONS_FILE
        if not path.is_file():
            raise ReportError(f"{path}: missing file (the probability traces need it)")
        keep = None if recordings is None else set(recordings)
        out: dict[str, dict[str, list]] = {}
        with open(path, newline="", encoding="utf-8") as fh:
            reader = csv.DictReader(fh)
            need = {"fold", "recording", "time_s", "label", "p_release"}
            if not need <= set(reader.fieldnames or ()):
                raise ReportError(f"{path}: needs the columns {sorted(need)}")
            for line, row in enumerate(reader, start=2):
                rec = row["recording"]
                if keep is not None and rec not in keep:
                    continue
                d = out.setdefault(rec, {"fold": [], "time_s": [], "label": [], "p_release": []})
                try:
                    d["fold"].append(int(row["fold"]))
                    d["time_s"].append(float(row["time_s"]))
                    d["label"].append(int(row["label"]))
                    d["p_release"].append(float(row["p_release"]))
                except ValueError:
                    raise ReportError(f"{path} line {line}: not a number in {row}") from None
        return out


@dataclass(frozen=True)
class MissingRun:
    """A run folder without ``metrics.json``, or sweep jobs that have no folder at all."""

    dir: str
    reason: str
    log_tail: tuple[str, ...] = ()


@dataclass(frozen=True)
class Curve:
    """One curve of a side experiment: accuracy and early-release rate against ``x``.

    ``kind`` is ``guess_ratio`` (Fig. 15: a fraction of training labels hidden) or
    ``demo_length`` (seconds of demonstration used for training).
    """

    kind: str
    model: str
    split: str
    x: tuple[float, ...]
    accuracy: tuple[float, ...]
    early_release_rate: tuple[float, ...]
    note: str
    source: str


@dataclass
class Sweep:
    """Everything found under a sweep folder."""

    root: Path
    runs: list[Run]
    missing: list[MissingRun]
    curves: list[Curve]
    warnings: list[str]

    @property
    def synthetic(self) -> bool:
        return any(r.synthetic for r in self.runs)

    @property
    def splits(self) -> list[str]:
        return sorted({r.split for r in self.runs}, key=split_sort_key)

    def runs_of(self, split: str) -> list[Run]:
        return [r for r in self.runs if r.split == split]


def number(v: float | None) -> float:
    """A value a JSON file may hold as null, as a float (null: NaN)."""
    return math.nan if v is None else float(v)


def _parse_curves(path: Path, rel: str) -> list[Curve]:
    kind, xkey = CURVE_FILES[path.name]
    data = read_json(path, ReportError)
    items = data if isinstance(data, list) else [data]
    curves = []
    for i, item in enumerate(items):
        where = f"{rel}" + (f" item {i}" if isinstance(data, list) else "")
        curve = CurveFile.parse(item, where, ReportError)
        if xkey not in curve.model_fields_set:
            raise ReportError(f"{where}: missing field {xkey!r} (the x values of a {kind} curve)")
        x = tuple(number(v) for v in curve.x)
        acc = tuple(number(v) for v in curve.accuracy)
        er = tuple(number(v) for v in curve.early_release_rate)
        if not (len(x) == len(acc) == len(er)) or not x:
            raise ReportError(
                f"{where}: {xkey}, accuracy and early_release_rate must be non-empty lists of one "
                f"length, got {len(x)}, {len(acc)}, {len(er)}"
            )
        curves.append(
            Curve(
                kind=kind,
                model=curve.model or "?",
                split=curve.split or "?",
                x=x,
                accuracy=acc,
                early_release_rate=er,
                note=curve.note or "",
                source=rel,
            )
        )
    return curves


def _log_tail(folder: Path, n: int = 5) -> tuple[str, ...]:
    logs = sorted(folder.glob("*.log"))
    if not logs:
        return ()
    try:
        lines = logs[0].read_text(encoding="utf-8", errors="replace").splitlines()
    except OSError:
        return ()
    return tuple(line for line in lines[-n:] if line.strip())


def _expected_jobs(multirun: Path) -> int | None:
    """Jobs a basic-sweeper multirun asked for (product of comma lists), or None if unsure."""
    cfg = _read_yaml(multirun)
    try:
        task = cfg["hydra"]["overrides"]["task"]
    except (TypeError, KeyError):
        return None
    n = 1
    for o in task or []:
        _, _, value = str(o).partition("=")
        if any(c in value for c in "()[]{}*'\"\\"):
            return None  # sweep functions, lists or quoting: not counted here
        n *= len(value.split(",")) if "," in value else 1
    return n


def _is_run_folder(folder: Path) -> bool:
    return (folder / METRICS_FILE).is_file() or (folder / ".hydra" / "config.yaml").is_file()


def _assign_labels(runs: Sequence[Run]) -> None:
    """Name each run by its model, plus what tells variants of one model and split apart."""
    by_key: dict[tuple[str, str], list[Run]] = {}
    for r in runs:
        by_key.setdefault((r.model, r.split), []).append(r)
    clashing_models = {m for (m, _), rs in by_key.items() if len(rs) > 1}
    for r in runs:
        r.label = r.model
    for model in clashing_models:
        of_model = [r for r in runs if r.model == model]

        def variant(r: Run) -> tuple[str, ...]:
            return tuple(
                o for o in r.overrides if o.split("=", 1)[0].lstrip("+~") not in _NON_VARIANT_KEYS
            )

        common = set.intersection(*(set(variant(r)) for r in of_model))
        for r in of_model:
            extra = [o for o in variant(r) if o not in common]
            if extra:
                r.label = f"{model}[{','.join(extra)}]"
    # Still ambiguous (same overrides, e.g. two sweeps of one grid): the folder tells them apart.
    seen: dict[tuple[str, str], list[Run]] = {}
    for r in runs:
        seen.setdefault((r.label, r.split), []).append(r)
    for rs in seen.values():
        if len(rs) > 1:
            for r in rs:
                r.label = f"{r.label}@{r.rel}"


def collect(
    sweep_dir: str | os.PathLike[str], exclude: Iterable[str | os.PathLike[str]] = ()
) -> Sweep:
    """Read every run under ``sweep_dir``; raise :class:`ReportError` when there is none.

    ``exclude`` are folders not to search (the report's own output folder).
    """
    root = Path(sweep_dir)
    if not root.is_dir():
        raise ReportError(f"{root}: not a folder (expected a sweep or run folder)")
    skip = {Path(p).resolve() for p in exclude}
    runs: list[Run] = []
    missing: list[MissingRun] = []
    curves: list[Curve] = []
    warnings: list[str] = []
    folders: list[Path] = []
    multiruns: list[Path] = []
    for dirpath, dirnames, filenames in os.walk(root):
        here = Path(dirpath)
        if here.resolve() in skip:
            dirnames[:] = []
            continue
        dirnames[:] = sorted(d for d in dirnames if d not in (".hydra", "tensorboard", "models"))
        if _is_run_folder(here):
            folders.append(here)
        if MULTIRUN_FILE in filenames:
            multiruns.append(here)
        for name in (GUESS_RATIO_FILE, DEMO_LENGTH_FILE):
            if name in filenames:
                rel = str((here / name).relative_to(root))
                try:
                    curves += _parse_curves(here / name, rel)
                except ReportError as exc:
                    warnings.append(f"ignored {exc}")
    for folder in sorted(folders):
        rel = str(folder.relative_to(root)) if folder != root else "."
        path = folder / METRICS_FILE
        if not path.is_file():
            missing.append(
                MissingRun(rel, "no metrics.json (crashed or unfinished job)", _log_tail(folder))
            )
            continue
        metrics = MetricsFile.read(path, ReportError).dump()
        overrides = _read_yaml(folder / ".hydra" / "overrides.yaml")
        config = _read_yaml(folder / CONFIG_FILE)
        runs.append(
            Run(
                dir=folder,
                metrics=metrics,
                rel=rel,
                overrides=[str(o) for o in overrides] if isinstance(overrides, list) else [],
                config=config if isinstance(config, dict) else None,
            )
        )
    for mr in multiruns:
        want = _expected_jobs(mr / MULTIRUN_FILE)
        have = sum(1 for f in folders if f.parent == mr)
        if want is not None and have < want:
            rel = str(mr.relative_to(root)) if mr != root else "."
            missing.append(
                MissingRun(
                    rel,
                    f"{want - have} of the sweep's {want} jobs have no run folder (never started?)",
                )
            )
    if not runs:
        lost = (
            f"; {len(missing)} run folder(s) without one: {', '.join(m.dir for m in missing[:5])}"
            if missing
            else ""
        )
        raise ReportError(f"{root}: no metrics.json found (nothing to report){lost}")
    _assign_labels(runs)
    runs.sort(key=lambda r: (split_sort_key(r.split), r.label, r.rel))
    return Sweep(root=root, runs=runs, missing=missing, curves=curves, warnings=warnings)


def _fold_names(run: Run) -> list[str]:
    names = run.metrics.get("fold_names")
    if names is None:
        names = [str(f.get("name", f.get("fold"))) for f in run.folds]
    return sorted(str(n) for n in names)


def _flat(d: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    out: dict[str, Any] = {}
    for k, v in d.items():
        if isinstance(v, Mapping):
            out |= _flat(v, f"{prefix}{k}.")
        else:
            out[f"{prefix}{k}"] = v
    return out


def _eval_settings(run: Run) -> dict[str, Any] | None:
    """A run's ``eval`` block, flattened (None where neither metrics nor config has one)."""
    ev = run.metrics.get("eval")
    if ev is None and run.config:
        ev = run.config.get("eval")
    return _flat(ev) if isinstance(ev, Mapping) else None


def check_comparable(runs: Sequence[Run]) -> None:
    """Refuse runs that did not read the same data and, per split kind, the same split,
    the same folds of it and the same evaluation settings.

    Every model of a sweep must see the same folds (DESIGN.md, "Identical splits"); a split
    hash that differs between two runs of one kind means they were scored on different test
    sets, and a table putting them side by side would mislead. Runs of one split restricted
    to different folds (``folds=``), or graded with another cap, policy or timing, answer
    other questions: their pooled per-handover rates are not comparable either.
    """

    def fmt(r: Run, key: str) -> str:
        return f"{r.rel} ({key} {str(r.metrics.get(key))[:12]})"

    for r in runs:
        for key in ("split_hash", "dataset_hash"):
            if not r.metrics.get(key):
                raise ReportError(
                    f"{r.dir / METRICS_FILE}: has no {key}; cannot check that it is comparable"
                )
    first_ds = runs[0]
    for r in runs[1:]:
        if r.dataset_hash != first_ds.dataset_hash:
            raise ReportError(
                "the sweep's runs used different datasets: "
                f"{fmt(first_ds, 'dataset_hash')} vs {fmt(r, 'dataset_hash')}; "
                "report each dataset's runs separately"
            )
    by_kind: dict[str, Run] = {}
    for r in runs:
        ref = by_kind.setdefault(r.split, r)
        if r.split_hash != ref.split_hash:
            raise ReportError(
                f"runs of the {r.split!r} split used different split hashes: "
                f"{fmt(ref, 'split_hash')} vs {fmt(r, 'split_hash')}; every model must read the "
                "same saved split (re-run them with one dataset and one split config; for "
                "known_blocked, split.guard_s and split.window must match too)"
            )
        if _fold_names(r) != _fold_names(ref):
            a, b = set(_fold_names(ref)), set(_fold_names(r))
            raise ReportError(
                f"runs of the {r.split!r} split were scored on different folds: {ref.rel} "
                f"({len(a)} folds) vs {r.rel} ({len(b)} folds; "
                f"{len(a - b)} missing, {len(b - a)} extra, e.g. {sorted(a ^ b)[:2]}); a pooled "
                "per-handover rate over other folds is another test: run every model on the "
                "same folds (the same `folds=` override, or none)"
            )
        ea, eb = _eval_settings(ref), _eval_settings(r)
        if ea is not None and eb is not None and ea != eb:
            diff = sorted(k for k in set(ea) | set(eb) if ea.get(k) != eb.get(k))
            raise ReportError(
                f"runs of the {r.split!r} split were evaluated with different eval settings "
                f"({', '.join(f'eval.{k}: {ea.get(k)!r} vs {eb.get(k)!r}' for k in diff)}; "
                f"{ref.rel} vs {r.rel}); re-run them with one eval block to rank them"
            )
