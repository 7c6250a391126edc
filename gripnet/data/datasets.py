"""Samples of a labelled dataset: torch datasets of frames and causal windows, a flat NumPy view.

A *sample* is one labelled frame (label 0 hold or 1 release; frames labelled -1 are never
samples, but do serve as a window's history). :class:`Samples` lists them as (recording,
frame) pairs; :func:`select_samples` and :func:`fold_samples` pick them from a dataset index,
a split fold and a ``time_subsample`` (keep every n-th frame: 100 Hz frames are nearly
identical, so a subsample trains almost as well, much faster). Every view below takes the
same :class:`Samples`, so a torch model and an sklearn model of a sweep see the same frames.

* :class:`FrameDataset` -- item ``(x [rows, cols] float32, y, i)``;
* :class:`WindowDataset` -- item ``(x [k, rows, cols] float32, y, i)``, the frames
  ``t-(k-1)*stride, ..., t``: causal, never a frame after ``t`` (a window reaching before the
  first frame repeats frame 0);
* :func:`to_numpy` -- ``(X [N, n_sensels], y, groups)`` of the real sensels in the layout's
  ``sensel_index`` order, optionally windowed.

``i`` indexes :class:`GroupColumns` (recording, user, object, location, setting, gesture,
orientation, hand_relation, frame, time_s), which are built per column on demand so that a
million samples do not carry a million copies of their strings.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any, cast

import numpy as np
import torch
from torch.utils.data import Dataset

from gripnet.data.index import RECORDING_COLUMNS, DatasetIndex
from gripnet.data.splits import Split
from gripnet.errors import DatasetError
from gripnet.rules.window import window_offsets, window_span
from gripnet.sensors import SensorLayout

GROUP_NAMES = (*RECORDING_COLUMNS, "frame", "time_s")
PARTS = ("train", "val", "test")

# A window whose frames lie this many times further apart than k is read frame by frame
# instead of as one contiguous run.
_SPARSE_FACTOR = 4


def _check_positive_int(name: str, value: Any) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
        raise DatasetError(f"{name} must be an integer >= 1, got {value!r}")
    return int(value)


@dataclass(frozen=True)
class Samples:
    """Labelled frames as parallel arrays: recording position in the index, frame index."""

    rec: np.ndarray  # int32, position in DatasetIndex.recordings
    frame: np.ndarray  # int64

    def __post_init__(self) -> None:
        if self.rec.shape != self.frame.shape or self.rec.ndim != 1:
            raise DatasetError("Samples: rec and frame must be 1-D arrays of the same length")

    def __len__(self) -> int:
        return int(self.rec.size)

    def subset(self, which: np.ndarray) -> Samples:
        """The samples at ``which`` (a boolean mask or integer positions)."""
        return Samples(self.rec[which], self.frame[which])

    def labels(self, index: DatasetIndex) -> np.ndarray:
        """Label (int64: 0 hold, 1 release) per sample."""
        flat, starts = index.label_table()
        return flat[starts[self.rec] + self.frame].astype(np.int64)

    def by_recording(self) -> list[tuple[int, np.ndarray]]:
        """``(recording position, sample positions)`` per recording present, in index order."""
        order = np.argsort(self.rec, kind="stable")
        recs, first = np.unique(self.rec[order], return_index=True)
        bounds = [*first.tolist(), len(order)]
        return [(int(p), order[bounds[j] : bounds[j + 1]]) for j, p in enumerate(recs)]

    @classmethod
    def concat(cls, parts: list[Samples]) -> Samples:
        if not parts:
            return cls(np.empty(0, np.int32), np.empty(0, np.int64))
        return cls(np.concatenate([p.rec for p in parts]), np.concatenate([p.frame for p in parts]))


def select_samples(
    index: DatasetIndex,
    *,
    masks: Mapping[str, np.ndarray] | None = None,
    time_subsample: int = 1,
) -> Samples:
    """Labelled frames of ``index`` (in recording, then time order).

    ``masks`` maps recording id -> boolean mask over its frames (from
    :meth:`Split.fold_masks`); recordings not in it contribute nothing. ``time_subsample``
    ``n`` keeps frames whose index is a multiple of ``n``, the same frames in every view.
    """
    n = _check_positive_int("time_subsample", time_subsample)
    recs: list[np.ndarray] = []
    frames: list[np.ndarray] = []
    for p, r in enumerate(index.recordings):
        keep = r.labels >= 0
        if masks is not None:
            m = masks.get(r.id)
            if m is None:
                continue
            if m.shape != keep.shape:
                raise DatasetError(
                    f"mask for recording {r.id!r} has shape {m.shape}, expected ({r.n_frames},)"
                )
            keep = keep & m
        if n > 1:
            keep[np.arange(keep.size) % n != 0] = False
        t = np.flatnonzero(keep)
        if t.size:
            frames.append(t.astype(np.int64))
            recs.append(np.full(t.size, p, dtype=np.int32))
    if not frames:
        return Samples(np.empty(0, np.int32), np.empty(0, np.int64))
    return Samples(np.concatenate(recs), np.concatenate(frames))


def fold_samples(
    index: DatasetIndex,
    split: Split,
    fold: int | str,
    part: str,
    *,
    time_subsample: int = 1,
    val_fold: int | None = None,
) -> Samples:
    """The ``part`` (``train``, ``val`` or ``test``) samples of one fold of ``split``.

    ``val`` exists here only for frame-level splits given ``val_fold`` (another fold whose
    frames are split off training); :class:`gripnet.pipelines.datamodule.GripDataModule` also
    makes validation sets of whole recordings.
    """
    if part not in PARTS:
        raise DatasetError(f"part must be one of {', '.join(PARTS)}, got {part!r}")
    col = PARTS.index(part)
    masks: dict[str, np.ndarray] = {}
    for r in index.recordings:
        if split.level == "frame":
            m = split.train_val_test_masks(fold, r.id, val_fold)[col]
        else:
            if part == "val":
                raise DatasetError("recording-level splits have no val part of their own")
            m = split.fold_masks(fold, r.id)[0 if part == "train" else 1]
        if m.any():
            masks[r.id] = m
    return select_samples(index, masks=masks, time_subsample=time_subsample)


class GroupColumns:
    """Group columns aligned with samples: ``groups["user"][i]`` is sample ``i``'s user.

    Recording-level columns are expanded on access from one value per recording.
    """

    names = GROUP_NAMES

    def __init__(self, index: DatasetIndex, samples: Samples) -> None:
        self._index = index
        self._samples = samples
        self._per_rec: dict[str, np.ndarray] = {}

    def __len__(self) -> int:
        return len(self._samples)

    def __getitem__(self, name: str) -> np.ndarray:
        if name == "frame":
            return self._samples.frame.copy()
        if name == "time_s":
            return self._samples.frame / self._index.fps
        if name not in RECORDING_COLUMNS:
            raise KeyError(
                f"unknown group column {name!r}; expected one of {', '.join(GROUP_NAMES)}"
            )
        if name not in self._per_rec:
            self._per_rec[name] = self._index.column(name)
        return self._per_rec[name][self._samples.rec]

    def row(self, i: int) -> dict[str, Any]:
        """All group values of sample ``i``."""
        p, t = int(self._samples.rec[i]), int(self._samples.frame[i])
        rec = self._index.recordings[p]
        out: dict[str, Any] = {c: rec.column(c) for c in RECORDING_COLUMNS}
        out["frame"] = t
        out["time_s"] = t / self._index.fps
        return out

    def to_dict(self) -> dict[str, np.ndarray]:
        return {n: self[n] for n in self.names}


class _SampleDataset(Dataset):
    """Shared parts of the torch datasets: index, samples, labels, groups, masked grid."""

    def __init__(
        self,
        index: DatasetIndex,
        samples: Samples | None = None,
        *,
        time_subsample: int = 1,
        transform: Callable[[torch.Tensor], torch.Tensor] | None = None,
    ) -> None:
        if samples is None:
            samples = select_samples(index, time_subsample=time_subsample)
        elif time_subsample != 1:
            raise DatasetError("give time_subsample to select_samples when passing samples")
        if len(samples) and (samples.rec.min() < 0 or samples.rec.max() >= len(index)):
            raise DatasetError("samples refer to recordings outside the index")
        self.index = index
        self.samples = samples
        self.labels = sample_labels(index, samples)
        self.transform = transform
        self._mask = index.layout.mask.astype(np.float32)
        self._sources = [r.frames for r in index.recordings]
        self._rec = samples.rec
        self._frame = samples.frame
        self._groups: GroupColumns | None = None

    def __len__(self) -> int:
        return len(self.samples)

    @property
    def groups(self) -> GroupColumns:
        if self._groups is None:
            self._groups = GroupColumns(self.index, self.samples)
        return self._groups

    @property
    def layout(self) -> SensorLayout:
        return self.index.layout

    def _finish(self, frames: np.ndarray, i: int) -> tuple[torch.Tensor, int, int]:
        x = np.empty(frames.shape, dtype=np.float32)
        np.multiply(frames, self._mask, out=x)  # masked cells are zero, whatever the file holds
        xt = torch.from_numpy(x)
        if self.transform is not None:
            xt = self.transform(xt)
        return xt, int(self.labels[i]), int(i)

    def _check(self, i: int) -> int:
        n = len(self.samples)
        if i < 0:
            i += n
        if not 0 <= i < n:
            raise IndexError(f"sample {i} out of range for {n} samples")
        return i


class FrameDataset(_SampleDataset):
    """One frame per sample: ``(x [rows, cols] float32, y, i)``, masked cells zero.

    ``y`` is 0 (hold) or 1 (release); ``i`` indexes :attr:`groups`. Batches from a default
    ``DataLoader`` are ``(x [B, rows, cols], y int64 [B], i int64 [B])``.
    """

    def __getitem__(self, i: int) -> tuple[torch.Tensor, int, int]:
        i = self._check(int(i))
        t = int(self._frame[i])
        frames = self._sources[self._rec[i]].read(t, t + 1)
        return self._finish(frames[0], i)


class WindowDataset(_SampleDataset):
    """The causal window of the last ``k`` frames, ``stride`` frames apart, per sample.

    Item ``(x [k, rows, cols] float32, y, i)``: ``x[-1]`` is the sample's own frame ``t``,
    ``x[j]`` is frame ``t - (k-1-j)*stride``; a window reaching before the recording's first
    frame repeats frame 0. No frame after ``t`` is ever read, matching what the controller can
    see at time ``t``. The window is one contiguous read from the file.
    """

    def __init__(
        self,
        index: DatasetIndex,
        samples: Samples | None = None,
        *,
        k: int,
        stride: int = 1,
        time_subsample: int = 1,
        transform: Callable[[torch.Tensor], torch.Tensor] | None = None,
    ) -> None:
        self.k = _check_positive_int("window k", k)
        self.stride = _check_positive_int("window stride", stride)
        super().__init__(index, samples, time_subsample=time_subsample, transform=transform)
        self._offsets = window_offsets(self.k, self.stride)

    @property
    def span(self) -> int:
        """Frames from the window's first to its last frame, inclusive."""
        return window_span(self.k, self.stride)

    def __getitem__(self, i: int) -> tuple[torch.Tensor, int, int]:
        i = self._check(int(i))
        t = int(self._frame[i])
        src = self._sources[self._rec[i]]
        idx = np.maximum(t - self._offsets, 0)
        if self.stride <= _SPARSE_FACTOR:
            lo = int(idx[0])
            block = src.read(lo, t + 1)
            frames = block[idx - lo] if (self.stride > 1 or lo == 0) else block
        else:
            frames = src.take(idx)
        return self._finish(frames, i)


def sample_labels(index: DatasetIndex, samples: Samples) -> np.ndarray:
    """The labels of ``samples`` (0 hold, 1 release); a frame labelled -1 is no sample."""
    y = samples.labels(index)
    if np.any(y < 0):
        raise DatasetError("samples include frames labelled -1 (ignore); they are not samples")
    return y


def to_numpy(
    index: DatasetIndex,
    samples: Samples | None = None,
    *,
    window: tuple[int, int] | int | None = None,
) -> tuple[np.ndarray, np.ndarray, GroupColumns]:
    """``(X float32 [N, n_sensels], y int64 [N], groups)`` for sklearn-style models.

    Columns are the layout's real sensels in ``sensel_index`` order. With ``window`` ``k`` or
    ``(k, stride)``, row ``i`` concatenates the sensels of the ``k`` causal window frames,
    oldest first (``[N, k * n_sensels]``). Frames are read one recording at a time, so the
    only large allocation is ``X`` itself.
    """
    if samples is None:
        samples = select_samples(index)
    if window is None:
        k, stride = 1, 1
    elif isinstance(window, (int, np.integer)) and not isinstance(window, bool):
        k, stride = _check_positive_int("window k", window), 1
    else:
        k, stride = cast("tuple[int, int]", window)  # (k, stride); anything else fails here
        k = _check_positive_int("window k", k)
        stride = _check_positive_int("window stride", stride)
    cols = index.layout.sensel_index
    ns = cols.size
    n = len(samples)
    X = np.empty((n, k * ns), dtype=np.float32)
    y = sample_labels(index, samples)
    offsets = window_offsets(k, stride)
    for p, where in samples.by_recording():
        t = samples.frame[where]
        src = index.recordings[p].frames
        lo = max(0, int(t.min()) - int(offsets[0]))
        hi = int(t.max()) + 1
        flat = src.read(lo, hi).reshape(hi - lo, -1)[:, cols].astype(np.float32)
        for j, off in enumerate(offsets):
            X[where, j * ns : (j + 1) * ns] = flat[np.maximum(t - off, 0) - lo]
    return X, y, GroupColumns(index, samples)
