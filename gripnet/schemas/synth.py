"""``synth.json``: the parameters of a synthetic dataset's generation, beside ``manifest.csv``.

An export copies it into its manifest (``training_data.synth``); the closed-loop simulator
rebuilds the generator's world from ``generator`` and ``recordings`` there.
"""

from __future__ import annotations

from typing import Any, Literal

from gripnet.schemas.base import Bool, FileModel, Int, Num, Part, Str

SYNTH_FILE = "synth.json"


class Generator(Part):
    """Which preset, at which seed, by which generator version: enough to regenerate it."""

    preset: Str
    full: Bool
    seed: Int
    version: Str


class Glove(Part):
    layout: Str
    dead_sensels: list[Int]
    sensor: dict[str, Num]


class SynthFile(FileModel):
    schema_name = "synth"

    synthetic: Literal[True]
    generator: Generator
    description: Str
    n_recordings: Int
    duration_s: Num
    handover_s: Num
    snr_db: Num | None
    audio: Bool
    # The users' traits and the calibration block document the world; no code reads them
    # back (the simulator regenerates users from the seed), so they stay free-form here.
    users: list[dict[str, Any]]
    glove: Glove
    calibration: dict[str, Any]
    recordings: list[Str]
    schema_version: Literal[1] = 1
