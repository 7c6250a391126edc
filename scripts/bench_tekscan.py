#!/usr/bin/env python
"""Reading a Tekscan ASCII movie: ``read_tekscan`` against ``pandas.read_csv`` and
``numpy.loadtxt`` on the same data.

    python scripts/bench_tekscan.py                 # 60 s at 100 Hz on the 52 x 46 grid
    python scripts/bench_tekscan.py --seconds 10 --repeat 5

Writes (in a temporary folder) a movie of the built-in ``tekscan_4256e_52x46`` layout -- values
with two decimals, about 40% zeros, masked cells ``B`` -- with ``write_tekscan``, then times,
best of ``--repeat`` runs each:

* ``read_tekscan``: the whole file, header to closing ``@@``, validated, frames ``[T, 46, 52]``;
* ``pandas.read_csv (data rows)``: pandas' C parser on the data rows of the same file: header
  skipped, ``Frame`` lines taken as comments, ``B`` read as NaN, float32, stopped before the
  closing ``@@`` (pandas is a benchmark-only dependency: ``pip install gripnet[bench]``);
* ``loadtxt (data rows only)``: ``numpy.loadtxt`` on the data rows alone, already cut out of the
  file with ``B`` replaced by ``nan`` (that preparation is not timed): loadtxt's best case;
* ``loadtxt (whole file)``: read the file, replace ``B`` by ``nan``, and ``numpy.loadtxt`` with
  the header skipped and the ``Frame`` / ``@@`` lines taken as comments.

MB/s is the movie file's size over the time, for every method, so the rows compare directly;
"vs pandas" is how many times faster than the pandas call a method is (above 1 is faster).
All results are checked to agree before the table is printed.
"""

from __future__ import annotations

import argparse
import io
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from gripnet.io.tekscan import read_tekscan, write_tekscan
from gripnet.sensors import tekscan_4256e_52x46


def make_frames(n_frames: int, seed: int = 0) -> tuple[np.ndarray, object]:
    """Pressures like a grip: a smooth rise and fall, sensel noise, two decimals, many zeros."""
    layout = tekscan_4256e_52x46()
    rng = np.random.default_rng(seed)
    t = np.linspace(0.0, 1.0, n_frames, dtype=np.float64)
    envelope = np.sin(np.pi * t) ** 2
    gain = rng.gamma(2.0, 6.0, size=layout.n_sensels)
    values = envelope[:, None] * gain[None, :] + rng.normal(0.0, 1.5, (n_frames, layout.n_sensels))
    values[values < 1.0] = 0.0  # below the noise threshold the export writes 0
    frames = np.zeros((n_frames, *layout.shape), dtype=np.float32)
    frames[:, layout.mask] = np.round(values, 2)
    return frames, layout


def best_of(repeat: int, fn: Callable[[], object]) -> tuple[float, object]:
    best, out = float("inf"), None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out


def main() -> None:
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("--seconds", type=float, default=60.0, help="movie length (default 60)")
    ap.add_argument("--fps", type=float, default=100.0, help="frame rate (default 100)")
    ap.add_argument("--repeat", type=int, default=3, help="runs per method, best kept (3)")
    args = ap.parse_args()

    n_frames = int(round(args.seconds * args.fps))
    frames, layout = make_frames(n_frames)
    layout = layout.with_fps(args.fps)
    rows, cols = layout.shape
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "movie.csv"
        t0 = time.perf_counter()
        write_tekscan(path, frames, layout)
        write_s = time.perf_counter() - t0
        size_mb = path.stat().st_size / 1e6
        print(
            f"movie: {n_frames} frames of {cols} x {rows} at {args.fps:g} Hz, "
            f"{size_mb:.1f} MB (written in {write_s:.2f} s)"
        )

        text = path.read_text()
        lines = text.split("\n")
        header_lines = lines.index("ASCII_DATA @@") + 1
        data_rows = "\n".join(
            ln for ln in lines[header_lines:] if ln and not ln.startswith("Frame") and ln != "@@"
        ).replace("B", "nan")

        def loadtxt_rows() -> np.ndarray:
            out = np.loadtxt(io.StringIO(data_rows), delimiter=",", dtype=np.float32)
            return out.reshape(-1, rows, cols)

        def loadtxt_file() -> np.ndarray:
            body = path.read_text().replace("B", "nan")
            out = np.loadtxt(
                io.StringIO(body),
                delimiter=",",
                dtype=np.float32,
                skiprows=header_lines,
                comments=("Frame", "@@"),
            )
            return out.reshape(-1, rows, cols)

        def pandas_rows() -> np.ndarray:
            import pandas as pd

            out = pd.read_csv(
                path,
                skiprows=header_lines,
                header=None,
                comment="F",  # the 'Frame N' lines; no data cell holds an F
                na_values=["B"],
                nrows=n_frames * rows,  # stop before the closing '@@'
                dtype=np.float32,
                engine="c",
            ).to_numpy()
            return out.reshape(-1, rows, cols)

        results = {
            "read_tekscan": best_of(args.repeat, lambda: read_tekscan(path).frames),
            "pandas.read_csv (data rows)": best_of(args.repeat, pandas_rows),
            "loadtxt (data rows only)": best_of(args.repeat, loadtxt_rows),
            "loadtxt (whole file)": best_of(args.repeat, loadtxt_file),
        }

    for name, (_, out) in results.items():
        got = np.nan_to_num(np.asarray(out), nan=0.0)
        if not np.array_equal(got, frames):
            raise SystemExit(f"{name} does not give back the frames that were written")
    baseline = results["pandas.read_csv (data rows)"][0]
    print(f"\n{'method':<28} {'seconds':>8} {'MB/s':>8} {'vs pandas':>10}")
    for name, (secs, _) in results.items():
        print(f"{name:<28} {secs:>8.3f} {size_mb / secs:>8.1f} {baseline / secs:>10.2f}")


if __name__ == "__main__":
    main()
