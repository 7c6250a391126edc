"""Frames of any glove from array files: ``.npy``, ``.npz`` and MATLAB ``.mat``.

Each file holds one movie ``[T, rows, cols]`` of pressures. ``.npz`` and ``.mat`` files may
hold several arrays: name the one to use with ``key`` (it may be left out when the file holds
exactly one). MATLAB v7.3 files are HDF5, which ``scipy.io.loadmat`` does not read: save them
with ``-v7`` or export ``.npy``.
"""

from __future__ import annotations

import os
import zipfile
from pathlib import Path

import numpy as np

from gripnet.errors import RecordingError

SUFFIXES = (".npy", ".npz", ".mat")


def _pick(arrays: dict[str, np.ndarray], key: str | None, path: Path, what: str) -> np.ndarray:
    if key is not None:
        if key not in arrays:
            raise RecordingError(
                f"{path}: no {what} {key!r}; it holds {', '.join(sorted(arrays)) or 'none'}"
            )
        return arrays[key]
    if len(arrays) != 1:
        raise RecordingError(
            f"{path}: holds {len(arrays)} {what}s ({', '.join(sorted(arrays))}); name one with --key"
        )
    return next(iter(arrays.values()))


def read_array(path: str | os.PathLike[str], key: str | None = None) -> np.ndarray:
    """The array in ``path`` (``key``: the array's name in a ``.npz`` or ``.mat`` file)."""
    path = Path(path)
    if not path.is_file():
        raise RecordingError(f"{path}: file not found")
    suffix = path.suffix.lower()
    try:
        if suffix == ".npy":
            arr = np.load(path, allow_pickle=False)
        elif suffix == ".npz":
            with np.load(path, allow_pickle=False) as z:
                arr = _pick({k: z[k] for k in z.files}, key, path, "array")
        elif suffix == ".mat":
            import scipy.io

            try:
                mat = scipy.io.loadmat(path)
            except NotImplementedError:
                raise RecordingError(
                    f"{path}: a MATLAB v7.3 (HDF5) file; save it with -v7 or as .npy"
                ) from None
            arrays = {k: v for k, v in mat.items() if not k.startswith("__")}
            arr = _pick(arrays, key, path, "variable")
        else:
            raise RecordingError(
                f"{path}: unknown array file type {suffix!r}; expected {', '.join(SUFFIXES)}"
            )
    except (ValueError, OSError, zipfile.BadZipFile) as exc:
        raise RecordingError(f"{path}: cannot read ({exc})") from None
    return np.asarray(arr)


def read_frames(path: str | os.PathLike[str], key: str | None = None) -> np.ndarray:
    """A movie ``[T, rows, cols]`` of finite, non-negative numbers from an array file."""
    arr = read_array(path, key)
    if arr.ndim != 3:
        raise RecordingError(
            f"{path}: expected frames [T, rows, cols], got shape {list(arr.shape)}"
        )
    if arr.shape[0] == 0:
        raise RecordingError(f"{path}: holds no frame")
    if not np.issubdtype(arr.dtype, np.number) or np.issubdtype(arr.dtype, np.complexfloating):
        raise RecordingError(f"{path}: frames must be real numbers, got dtype {arr.dtype}")
    return arr


def default_mask(frames: np.ndarray) -> np.ndarray:
    """Cells that ever read non-zero (a glove's real sensels), or every cell if none does."""
    with np.errstate(invalid="ignore"):
        mask = np.any(np.nan_to_num(frames, nan=0.0) != 0, axis=0)
    return mask if mask.any() else np.ones(frames.shape[1:], dtype=bool)


def read_mask(
    path: str | os.PathLike[str], shape: tuple[int, int], key: str | None = None
) -> np.ndarray:
    """A boolean sensel mask ``[rows, cols]`` (non-zero = real sensel) matching ``shape``."""
    arr = read_array(path, key)
    if arr.shape != tuple(shape):
        raise RecordingError(f"{path}: mask has shape {list(arr.shape)}, the frames {list(shape)}")
    mask = arr.astype(bool)
    if not mask.any():
        raise RecordingError(f"{path}: the mask marks no real sensel")
    return mask


def read_labels(path: str | os.PathLike[str], n_frames: int, key: str | None = None) -> np.ndarray:
    """Per-frame labels: 0 hold, 1 release, -1 ignore; one per frame."""
    arr = read_array(path, key).reshape(-1)  # [T], [T, 1] and [1, T] all mean one per frame
    if arr.shape != (n_frames,):
        raise RecordingError(f"{path}: {arr.size} labels for {n_frames} frames")
    if not np.isin(arr, (-1, 0, 1)).all():
        bad = arr[~np.isin(arr, (-1, 0, 1))][:3]
        raise RecordingError(
            f"{path}: labels must be 0 (hold), 1 (release) or -1 (ignore), got {bad.tolist()}"
        )
    return arr.astype(np.int8)
