"""Benchmark the synthetic handover generator: frames per second, against np.save as a yardstick.

    python scripts/bench_synth.py                  # tiny and paper, frames + audio + end to end
    python scripts/bench_synth.py --presets paper --no-end-to-end

Stages, each timed over all recordings of a preset:

* ``frames``  -- the pressure movie only (timeline, force, patches, sensor model), in memory;
* ``np.save`` -- writing those same frames with ``np.save`` to an in-memory buffer: the
  cheapest thing any generator must do with its output, so ``x np.save`` (the frames stage's
  time over this one) says how much the physics costs on top of merely storing the result, and
  stays meaningful on another machine;
* ``audio``   -- the 16 kHz audio tracks (``gripnet.synth.audio``);
* ``dataset`` -- ``generate_dataset`` end to end into a temporary folder (frames, audio, WAV and
  npy files, meta.json, manifest).
"""

from __future__ import annotations

import argparse
import io
import shutil
import tempfile
import time
from pathlib import Path

import numpy as np

from gripnet.catalog import OBJECTS
from gripnet.cli._common import ExtendAction
from gripnet.synth.generate import generate_dataset, make_glove, recording_seed
from gripnet.synth.handover import HandoverSpec, child_seed, sample_timeline, synth_frames
from gripnet.synth.presets import get_preset
from gripnet.synth.users import make_users


def _specs(preset, users):
    for cell in preset.recordings:
        yield (
            cell,
            HandoverSpec(
                users[cell.user],
                OBJECTS[cell.object],
                cell.location,
                cell.setting,
                duration_s=preset.duration_s,
                handover_s=preset.handover_s,
            ),
        )


def bench_preset(name: str, seed: int, *, full: bool, end_to_end: bool) -> list[tuple]:
    """Rows (preset, stage, recordings, frames, seconds) for one preset."""
    preset = get_preset(name, full=full)
    users = make_users(seed, preset.n_users)
    glove = make_glove(seed)
    n_rec = len(preset)
    rows = []

    frames_total, t_frames, t_save = 0, 0.0, 0.0
    timelines = []
    for cell, spec in _specs(preset, users):
        ss = recording_seed(seed, cell)
        t0 = time.perf_counter()
        tl = sample_timeline(
            np.random.default_rng(child_seed(ss, 0)),
            spec.user,
            duration_s=spec.duration_s,
            handover_s=spec.handover_s,
        )
        sf = synth_frames(spec, tl, np.random.default_rng(child_seed(ss, 1)), glove)
        t1 = time.perf_counter()
        np.save(io.BytesIO(), sf.frames)
        t2 = time.perf_counter()
        t_frames += t1 - t0
        t_save += t2 - t1
        frames_total += sf.frames.shape[0]
        timelines.append((spec, tl, ss))
    rows.append((name, "frames", n_rec, frames_total, t_frames))
    rows.append((name, "np.save", n_rec, frames_total, t_save))

    from gripnet.synth.audio import synth_handover_audio

    t0 = time.perf_counter()
    for spec, tl, ss in timelines:
        synth_handover_audio(
            np.random.default_rng(child_seed(ss, 2)),
            command_s=tl.command_s,
            duration_s=spec.duration_s,
            speaker=spec.user.voice,
        )
    rows.append((name, "audio", n_rec, frames_total, time.perf_counter() - t0))

    if end_to_end:
        tmp = Path(tempfile.mkdtemp(prefix="bench_synth_"))
        try:
            t0 = time.perf_counter()
            generate_dataset(preset, tmp / "ds", seed, progress=False)
            elapsed = time.perf_counter() - t0
            size = sum(p.stat().st_size for p in (tmp / "ds").rglob("*") if p.is_file())
            rows.append((name, f"dataset ({size / 2**20:.0f} MiB)", n_rec, frames_total, elapsed))
        finally:
            shutil.rmtree(tmp, ignore_errors=True)
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--presets", action=ExtendAction, nargs="+", default=["tiny", "paper"])
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--full", action="store_true", help="the paper preset's 396 recordings")
    parser.add_argument("--no-end-to-end", action="store_true", help="skip generate_dataset")
    args = parser.parse_args()

    rows = []
    for name in args.presets:
        rows += bench_preset(name, args.seed, full=args.full, end_to_end=not args.no_end_to_end)

    save_time = {r[0]: r[4] for r in rows if r[1] == "np.save"}
    header = f"{'preset':<7} {'stage':<18} {'recordings':>10} {'frames':>9} {'seconds':>8} {'frames/s':>10} {'x np.save':>9}"
    print(header)
    print("-" * len(header))
    for preset, stage, n_rec, n_frames, sec in rows:
        ratio = sec / save_time[preset] if save_time.get(preset) else float("nan")
        print(
            f"{preset:<7} {stage:<18} {n_rec:>10} {n_frames:>9} {sec:>8.2f} "
            f"{n_frames / sec:>10.0f} {ratio:>9.1f}"
        )


if __name__ == "__main__":
    main()
