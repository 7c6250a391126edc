"""Find the receiver's spoken release command ("okay", "I got it") in a demonstration's audio.

Section 3.2.3 of the paper labels every demonstration by the moment the receiver says a short
*multi-syllable* word, found in the audio at 0.01 s resolution; the release moment is 0.25 s
earlier (:mod:`gripnet.rules.labels`). The paper chose multi-syllable words because their
waveform has a distinct pattern (its Fig. 5); this module looks for exactly that pattern --
two or more voiced, harmonic syllables within about a second -- and refuses to guess when it
is absent or not unique, because a wrong command time silently mislabels every frame of the
recording. All thresholds are in :class:`CommandDetectorConfig`.

How it works, on frames every 10 ms:

1. **Noise floor.** Per frequency bin, the median power over 1 s blocks (scaled from median to
   mean), then the 30th percentile of those over an 11 s span: site background (rumble,
   generator hum) is stationary on that scale; an utterance (< 1.5 s), hammer strikes (tens
   of ms) and a power tool running a few seconds are not, so they do not raise it. Features
   are measured relative to this floor, which whitens the background: hum lines and brown
   noise vanish.
2. **Levels.** The mean over the 200-4000 Hz bins of power / floor (25 ms window); the same
   over 200-1200 Hz (where vowels have their first formant) relative to its 2 s running median.
3. **Harmonicity.** On a 64 ms window (fine enough in frequency to resolve the harmonics of a
   70 Hz voice), the spectrum over a floor that may follow the local level by +-6 dB is
   sampled with a harmonic comb for every F0 from 70 to 400 Hz: for each harmonic up to 3 kHz,
   the level at the harmonic minus the level halfway to its neighbours, clipped to +-6 dB so
   that one strong spectral line (a ringing hammer, a whistle) cannot fake a comb. Summed,
   divided by sqrt(number of harmonics) and by the spread of one such contrast in this track's
   own noise, it is a z-score: how far above chance the frame's harmonic pattern is. It is
   pooled over adjacent F0s and averaged over 3 frames, as a voice's F0 drifts slowly.
4. **Steady tones.** The same comb on the *median over 1.5 s* of the whitened spectrum finds
   what is harmonic most of the time: a power tool's motor, never a voice (its harmonics
   glide and its syllables leave gaps). Candidates near a steady tone are rejected.
5. **Strikes.** On a 2 ms envelope, a rise of >= 12 dB within 6 ms over the mean level of the
   20 ms before (a mean, because a low voice's envelope dips deeply between glottal pulses),
   then a steady fall of >= 8 dB (>= 80 dB/s: a ring decays exponentially, a vowel holds its
   level) while no louder moment follows, is a strike. Frames from its attack until its ring
   has died away are masked out: a single burst never counts as voicing, however its ring
   happens to look. A weakly harmonic run that starts loudest and falls >= 1 dB per 10 ms
   throughout is a ring the detector missed (a strike landing in another's ring) and is
   dropped; one that leads into an utterance, reaches its peak within 4 ms and then only
   decays (a slowly ringing strike) is not taken as its first syllable.
6. **Voiced runs and syllables.** Loud, unmasked frames form runs with hysteresis: a run with
   frames above ``harmonicity_threshold`` is a syllable on its own; weaker runs (somewhat
   harmonic, or loud in the vowel band and a little harmonic -- the reduced second syllable
   of "got it", a short vowel under a steep pitch fall) count only next to such a strong run.
   Runs shorter than 40 ms are dropped; runs longer than 1 s are steady tonal noise (a voice
   does not hold one vowel for a second) and veto everything within 0.35 s. Runs split into
   syllables at level dips >= 4 dB deep ("all right" is voiced throughout).
7. **Candidates.** Runs no more than 0.35 s apart form a candidate utterance; it is plausible
   with >= 2 syllables, a span of 0.2-1.5 s and a score (harmonicity accumulated over its
   voiced frames) of at least ``min_score``. One plausible candidate: that is the command.
   None: :class:`NoCommandError`. Several, with the runner-up scoring >= ``ambiguity_ratio``
   times the best: :class:`AmbiguousCommandError`.
8. **Onset.** On a 1 ms voice-band envelope (4 ms smoothing) around the first syllable, walk
   back from inside it down its rising edge until the envelope is within 2 dB of the local
   floor, across dips of up to 25 ms after something louder (a /g/ or /k/ burst before its
   vowel), never into a strike's ring, and stopping where the envelope rises again (the tail
   of an earlier sound). That sample is the command onset, reported on the 0.01 s grid.

scripts/bench_command_detection.py measures the accuracy per SNR, on generated tracks and on
espeak-ng speech in site noise that the generator did not make.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields, replace
from typing import Any

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view
from scipy import fft as sp_fft
from scipy import ndimage, signal

from gripnet.errors import LabelingError

__all__ = [
    "AmbiguousCommandError",
    "CommandCandidate",
    "CommandDetection",
    "CommandDetectorConfig",
    "NoCommandError",
    "detect_command",
]


class NoCommandError(LabelingError):
    """No multi-syllable voiced utterance was found in the audio track.

    ``candidates`` holds every segment that was considered, best first, with the reason each
    was rejected.
    """

    def __init__(self, message: str, candidates: tuple[CommandCandidate, ...] = ()) -> None:
        super().__init__(message)
        self.candidates = candidates


class AmbiguousCommandError(LabelingError):
    """Several plausible utterances, none clearly the command: the track needs a human.

    ``candidates`` holds every segment that was considered, best first.
    """

    def __init__(self, message: str, candidates: tuple[CommandCandidate, ...] = ()) -> None:
        super().__init__(message)
        self.candidates = candidates


@dataclass(frozen=True)
class CommandDetectorConfig:
    """Every threshold of :func:`detect_command`; the labelling config exposes them all.

    Levels are in dB relative to the noise floor unless said otherwise; harmonicities are
    z-scores (standard deviations of the comb statistic in this track's noise, see the module
    docstring); times in seconds. The defaults were set on generated tracks and checked on the
    espeak-ng fixtures (tests/fixtures/speech/).
    """

    # Analysis grid: 10 ms frames; a 25 ms window for levels, 64 ms for harmonics.
    hop_s: float = 0.01
    energy_window_s: float = 0.025
    pitch_window_s: float = 0.064
    voice_band_hz: tuple[float, float] = (200.0, 4000.0)
    # Noise floor: per-bin block medians, then this percentile over the span; the floor
    # used for harmonicity may follow the local level by level_drift_db (low, high).
    noise_block_s: float = 1.0
    noise_span_s: float = 11.0
    noise_percentile: float = 30.0
    level_drift_db: tuple[float, float] = (-6.0, 6.0)
    # Harmonic comb: F0 grid (relative step), harmonics up to harmonic_max_hz (at most
    # max_harmonics), each harmonic's contrast clipped to +-contrast_clip_db.
    f0_min_hz: float = 70.0
    f0_max_hz: float = 400.0
    f0_step: float = 0.015
    harmonic_max_hz: float = 3000.0
    max_harmonics: int = 16
    contrast_clip_db: float = 6.0
    # Frames: loud above energy_threshold_db; a syllable needs harmonicity_threshold, a weak
    # syllable next to one weak_harmonicity_threshold, or a vowel-band level vowel_level_db
    # above the local background with vowel_harmonicity.
    energy_threshold_db: float = 1.0
    harmonicity_threshold: float = 5.0
    weak_harmonicity_threshold: float = 3.5
    vowel_band_hz: tuple[float, float] = (200.0, 1200.0)
    vowel_level_db: float = 6.0
    vowel_harmonicity: float = 2.5
    # Strikes: rise by impulse_rise_db within impulse_rise_s over the mean of the
    # impulse_pre_s before; then fall by impulse_decay_db within impulse_decay_s, at least
    # impulse_decay_rate_db_s all the way; masked until impulse_end_db above the floor (at most
    # impulse_max_mask_s). A voiced run below ring_harmonicity that starts loudest and falls
    # by ring_fall_db at >= 1 dB / 10 ms is a ring the detector missed; so is one leading into
    # the utterance that reaches its peak within ring_attack_s and then only decays.
    impulse_rise_db: float = 12.0
    impulse_rise_s: float = 0.006
    impulse_pre_s: float = 0.02
    impulse_decay_db: float = 8.0
    impulse_decay_s: float = 0.12
    impulse_decay_rate_db_s: float = 80.0
    impulse_max_mask_s: float = 0.4
    impulse_end_db: float = 1.5
    ring_fall_db: float = 6.0
    ring_harmonicity: float = 8.0
    ring_attack_s: float = 0.004
    # Voiced runs: min_run_s .. max_run_s long (longer: steady tonal noise); a steady tone is
    # also a comb z-score of steady_threshold on the median spectrum over steady_window_s.
    min_run_s: float = 0.04
    max_run_s: float = 1.0
    steady_window_s: float = 1.5
    steady_step_s: float = 0.25
    steady_threshold: float = 12.0
    steady_percentile: float = 25.0
    # Syllables and candidates: syllables are level peaks syllable_dip_db above the dips
    # between them, min_syllable_distance_s apart; runs max_gap_s apart group into one
    # candidate (a weak run before the first syllable: max_lead_gap_s and an F0 within
    # lead_f0_ratio); a plausible one has min_syllables, lasts min..max_utterance_s and scores
    # (sum over voiced frames of min(harmonicity, harmonicity_cap) x hop) at least min_score;
    # a runner-up scoring ambiguity_ratio x the best makes the track ambiguous.
    syllable_dip_db: float = 4.0
    min_syllable_distance_s: float = 0.05
    max_gap_s: float = 0.35
    max_lead_gap_s: float = 0.15
    lead_f0_ratio: float = 1.4
    min_syllables: int = 2
    min_utterance_s: float = 0.2
    max_utterance_s: float = 1.5
    harmonicity_cap: float = 12.0
    min_score: float = 0.6
    ambiguity_ratio: float = 0.5
    # Onset: on a 1 ms envelope in onset_band_hz smoothed over onset_smooth_s, walk back
    # (at most onset_lookback_s) to onset_low_db above the local floor (measured over
    # onset_floor_s before), across dips up to onset_bridge_s after something onset_bridge_db
    # loud, stopping where the level rises again by onset_rise_db; report on resolution_s.
    onset_band_hz: tuple[float, float] = (150.0, 4000.0)
    onset_smooth_s: float = 0.004
    onset_low_db: float = 2.0
    onset_bridge_s: float = 0.025
    onset_bridge_db: float = 6.0
    onset_rise_db: float = 4.0
    onset_lookback_s: float = 0.2
    onset_floor_s: float = 1.5
    resolution_s: float = 0.01

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            values = value if isinstance(value, tuple) else (value,)
            if isinstance(value, tuple) and len(value) != 2:
                raise LabelingError(f"command detector: {f.name} must be (low, high)")
            for v in values:
                if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
                    raise LabelingError(
                        f"command detector: {f.name} must be a finite number, got {value!r}"
                    )
        positive = (
            "hop_s", "energy_window_s", "pitch_window_s", "noise_block_s", "noise_span_s",
            "f0_min_hz", "f0_step", "harmonic_max_hz", "contrast_clip_db", "impulse_rise_s",
            "impulse_pre_s", "impulse_decay_s", "impulse_decay_rate_db_s", "min_run_s",
            "max_run_s", "steady_window_s", "steady_step_s", "min_syllable_distance_s",
            "max_utterance_s", "lead_f0_ratio", "harmonicity_cap", "onset_smooth_s",
            "onset_lookback_s", "onset_floor_s", "resolution_s", "ring_attack_s",
        )  # fmt: skip
        bad = [name for name in positive if getattr(self, name) <= 0]
        if bad:
            raise LabelingError(f"command detector: {', '.join(bad)} must be > 0")
        if not self.f0_min_hz < self.f0_max_hz:
            raise LabelingError("command detector: f0_min_hz must be < f0_max_hz")
        if not self.level_drift_db[0] <= 0 <= self.level_drift_db[1]:
            raise LabelingError("command detector: level_drift_db must be (<= 0, >= 0)")
        for name in ("voice_band_hz", "onset_band_hz", "vowel_band_hz"):
            lo, hi = getattr(self, name)
            if not 0 < lo < hi:
                raise LabelingError(f"command detector: {name} must be (low, high), 0 < low < high")
        if not 0 <= self.noise_percentile <= 100:
            raise LabelingError("command detector: noise_percentile must be in [0, 100]")
        if (
            not self.vowel_harmonicity
            <= self.weak_harmonicity_threshold
            <= self.harmonicity_threshold
        ):
            raise LabelingError(
                "command detector: need vowel_harmonicity <= weak_harmonicity_threshold <= "
                "harmonicity_threshold"
            )
        if self.min_syllables < 1 or self.max_harmonics < 2:
            raise LabelingError("command detector: min_syllables >= 1, max_harmonics >= 2")
        if not 0 < self.ambiguity_ratio <= 1:
            raise LabelingError("command detector: ambiguity_ratio must be in (0, 1]")
        if self.min_utterance_s > self.max_utterance_s:
            raise LabelingError("command detector: min_utterance_s must be <= max_utterance_s")

    def to_dict(self) -> dict[str, Any]:
        """Plain types only (tuples as lists), for JSON/YAML configs and ``meta.json``."""
        return {k: list(v) if isinstance(v, tuple) else v for k, v in asdict(self).items()}

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> CommandDetectorConfig:
        """Inverse of :meth:`to_dict`; unknown keys are an error (a typo must not be ignored)."""
        names = {f.name for f in fields(cls)}
        unknown = sorted(set(d) - names)
        if unknown:
            raise LabelingError(f"command detector: unknown setting(s) {unknown}")
        given: dict[str, Any] = {k: tuple(v) if isinstance(v, list) else v for k, v in d.items()}
        return cls(**given)


@dataclass(frozen=True)
class CommandCandidate:
    """One group of voiced runs considered as the command.

    ``onset_s`` is the refined onset (plausible candidates only; before rounding, else the
    first voiced frame); ``start_s``/``end_s`` the span of its voiced runs; ``score`` the
    harmonicity accumulated over its voiced frames; ``plausible`` whether it passed every test,
    and if not, ``reason`` says which it failed.
    """

    onset_s: float
    start_s: float
    end_s: float
    n_syllables: int
    voiced_s: float
    harmonicity: float
    f0_hz: float
    score: float
    plausible: bool
    reason: str = ""

    def describe(self) -> str:
        """One line for messages: time, syllables, length, score and why it was rejected."""
        return (
            f"{self.onset_s:.2f} s ({self.n_syllables} syllable"
            f"{'s' if self.n_syllables != 1 else ''}, {self.end_s - self.start_s:.2f} s long, "
            f"score {self.score:.2f}{': ' + self.reason if self.reason else ''})"
        )


@dataclass(frozen=True)
class CommandDetection:
    """The detected command.

    ``command_s`` is the onset on the ``resolution_s`` grid (0.01 s); ``onset_s`` the same
    onset before rounding; ``score`` the winning candidate's score; ``confidence`` in [0, 1] is
    1 - runner-up score / best score (1 when it had no plausible rival); ``candidates`` every
    group considered, best first, plausible or not.
    """

    command_s: float
    onset_s: float
    score: float
    confidence: float
    n_syllables: int
    end_s: float
    candidates: tuple[CommandCandidate, ...]


# --------------------------------------------------------------------------------------------


def detect_command(
    waveform: np.ndarray,
    sample_rate: int,
    *,
    config: CommandDetectorConfig | None = None,
    source: str = "",
) -> CommandDetection:
    """Find the onset of the spoken multi-syllable release command in ``waveform``.

    ``waveform`` is mono audio (any float or integer dtype; only relative levels matter).
    Returns a :class:`CommandDetection` whose ``command_s`` is on the 0.01 s grid. Raises
    :class:`NoCommandError` if no plausible utterance is present and
    :class:`AmbiguousCommandError` if several are, each naming the candidates (and ``source``,
    if given, at the front of the message); other unusable input (not mono, too short,
    non-finite) raises :class:`~gripnet.errors.LabelingError`. See the module docstring for
    the method.
    """
    cfg = config or CommandDetectorConfig()
    prefix = f"{source}: " if source else ""
    x = np.asarray(waveform)
    if x.ndim != 1:
        raise LabelingError(f"{prefix}audio must be mono (1-D), got shape {x.shape}")
    if isinstance(sample_rate, bool) or not isinstance(sample_rate, int | np.integer):
        raise LabelingError(f"{prefix}sample rate must be an integer, got {sample_rate!r}")
    fs = int(sample_rate)
    if fs < 4000:
        raise LabelingError(f"{prefix}sample rate must be >= 4000 Hz to hear a voice, got {fs}")
    if x.shape[0] < int(0.5 * fs):
        raise LabelingError(f"{prefix}audio is too short ({x.shape[0] / fs:.2f} s) to search")
    if not np.issubdtype(x.dtype, np.number) or np.iscomplexobj(x):
        raise LabelingError(f"{prefix}audio must hold real numbers, got dtype {x.dtype}")
    x = x.astype(np.float32)
    if not np.all(np.isfinite(x)):
        raise LabelingError(f"{prefix}audio holds non-finite (NaN/inf) samples")
    peak = float(np.max(np.abs(x)))
    if peak == 0.0:
        raise NoCommandError(
            f"{prefix}no multi-syllable voiced command found (the track is silent)"
        )
    x /= np.float32(peak)

    an = _analyse(x, fs, cfg)
    candidates = _candidates(an, cfg)
    candidates = [
        replace(c, onset_s=_refine_onset(x, fs, c.start_s, cfg, an)) if c.plausible else c
        for c in candidates
    ]
    plausible = [c for c in candidates if c.plausible]
    if not plausible:
        hint = (
            f" (best candidate at {candidates[0].describe()})"
            if candidates
            else " (no voiced sound above the noise floor)"
        )
        raise NoCommandError(
            f"{prefix}no multi-syllable voiced command found{hint}", tuple(candidates)
        )
    best = plausible[0]
    rivals = [c for c in plausible[1:] if c.score >= cfg.ambiguity_ratio * best.score]
    if rivals:
        close = sorted([best, *rivals], key=lambda c: c.onset_s)
        times = ", ".join(f"{c.onset_s:.2f} s" for c in close[:-1])
        times += f" and {close[-1].onset_s:.2f} s"
        scores = ", ".join(f"{c.score:.2f}" for c in close)
        raise AmbiguousCommandError(
            f"{prefix}{len(close)} plausible commands at {times} (scores {scores}; the best "
            f"must score at least {1 / cfg.ambiguity_ratio:.1f}x any other): set the command "
            "time by hand or cut the track",
            tuple(candidates),
        )
    runner = plausible[1].score if len(plausible) > 1 else 0.0
    command_s = round(round(best.onset_s / cfg.resolution_s) * cfg.resolution_s, 6)
    return CommandDetection(
        command_s=command_s,
        onset_s=best.onset_s,
        score=best.score,
        confidence=1.0 - runner / best.score,
        n_syllables=best.n_syllables,
        end_s=best.end_s,
        candidates=tuple(candidates),
    )


# --------------------------------------------------------------------------------------------
# Features


@dataclass(frozen=True)
class _Analysis:
    """Frame features of a track, kept together for the decisions (and for debugging)."""

    e_db: np.ndarray  # voice-band level over the floor, dB, per frame
    e_vowel_db: np.ndarray  # the level in the band of the first formant over the local level
    harm: np.ndarray  # harmonicity z-score per frame (0 where too quiet)
    f0: np.ndarray  # F0 of the best comb per frame (0 where too quiet)
    imp_frames: np.ndarray  # frames touched by a hammer strike or its ring
    imp_spans_s: tuple[tuple[float, float], ...]  # strikes: attack to end of ring
    steady: np.ndarray  # frames inside a steady harmonic sound (a power tool, a siren)
    fine_db: np.ndarray  # 10 ms-smoothed level (dB) of the high-passed signal, 2 ms steps
    fine_step_s: float


def _analyse(x: np.ndarray, fs: int, cfg: CommandDetectorConfig) -> _Analysis:
    nyq = 0.5 * fs
    hop = max(1, int(round(cfg.hop_s * fs)))
    n_frames = x.shape[0] // hop + 1
    block = max(1, int(round(cfg.noise_block_s / cfg.hop_s)))
    span_blocks = max(1, int(round(cfg.noise_span_s / cfg.noise_block_s)))

    # 1-2. Levels over the noise floor: the mean over bins of power / floor, so that
    # the loud low end of site noise does not swamp the bins where a voice has its harmonics.
    pe, dfe = _frames_power(x, fs, cfg.energy_window_s, hop, n_frames)
    fe = np.arange(pe.shape[1]) * dfe
    band = (fe >= cfg.voice_band_hz[0]) & (fe <= min(cfg.voice_band_hz[1], 0.95 * nyq))
    pb = pe[:, band]
    floor_e = _noise_floor(pb, block, span_blocks, cfg.noise_percentile)
    ratio = pb / floor_e
    e_db = 10.0 * np.log10(np.mean(ratio, axis=1))
    f1 = (fe[band] >= cfg.vowel_band_hz[0]) & (fe[band] <= cfg.vowel_band_hz[1])
    e_vowel_db = 10.0 * np.log10(np.mean(ratio[:, f1], axis=1))
    # Relative to the local background (2 s running median), which may drift off the floor.
    e_vowel_db -= ndimage.median_filter(
        e_vowel_db, size=int(round(2.0 / cfg.hop_s)) | 1, mode="nearest"
    )
    del pe, pb, floor_e, ratio

    # 3. Harmonicity, only where there is energy to explain (the rest cannot be voiced).
    pp, dfp = _frames_power(x, fs, cfg.pitch_window_s, hop, n_frames)
    n_bins = min(pp.shape[1], int(math.ceil(min(cfg.harmonic_max_hz * 1.1, nyq) / dfp)) + 2)
    pp = np.ascontiguousarray(pp[:, :n_bins])
    floor_p = _noise_floor(pp, block, span_blocks, cfg.noise_percentile)
    # Local level correction: the background drifts faster than the floor follows, and a floor
    # a few dB off changes the spread of the whitened spectrum below. The median over bins of
    # power / floor is the frame's noise level (harmonics fill a minority of bins); its running
    # median over half a second is immune to single syllables.
    ratio_med = np.median(pp[:, 2:] / floor_p[:, 2:], axis=1) / np.float32(math.log(2.0))
    level = ndimage.median_filter(ratio_med, size=int(round(0.5 / cfg.hop_s)) | 1, mode="nearest")
    # It may follow drifts of a few dB; anything louder for longer is not background.
    lo, hi = (10.0 ** (d / 10.0) for d in cfg.level_drift_db)
    floor_p *= np.clip(level, lo, hi).astype(np.float32)[:, None]
    f0_grid, pos, teeth = _comb(cfg, dfp)
    # The spread of one harmonic's contrast in noise, from a sample of frames (mostly
    # background; median absolute deviation, so a few voiced frames do not inflate it).
    sample = np.arange(0, n_frames, max(1, n_frames // 300))
    s_sample = 10.0 * np.log10(1.0 + pp[sample] / floor_p[sample])
    con = _tooth_contrasts(s_sample.astype(np.float32), pos, cfg.contrast_clip_db)[:, teeth]
    sigma = max(0.5, 1.4826 * float(np.median(np.abs(con - np.median(con)))))
    # 4. Steady tones, from the same whitened spectrum.
    steady = _steady_tones(pp, floor_p, pos, teeth, cfg)
    active = e_db >= cfg.energy_threshold_db
    near = np.flatnonzero(ndimage.binary_dilation(active, iterations=2))
    scores = np.zeros((n_frames, f0_grid.shape[0]), dtype=np.float32)
    if near.size:
        s = 10.0 * np.log10(1.0 + pp[near] / floor_p[near])
        scores[near] = _comb_scores(s.astype(np.float32), pos, teeth, cfg.contrast_clip_db)
    del pp, floor_p
    scores = ndimage.maximum_filter1d(scores, 3, axis=1)
    scores = ndimage.uniform_filter1d(scores, 3, axis=0)
    best = np.argmax(scores, axis=1)
    harm = scores[np.arange(n_frames), best] / np.float32(sigma)
    f0_track = f0_grid[best].astype(np.float32)
    harm[~active] = 0.0
    f0_track[~active] = 0.0

    # 5. Hammer strikes, on a 2 ms envelope of the high-passed signal.
    sos_hp = signal.butter(2, cfg.voice_band_hz[0], "highpass", fs=fs, output="sos")
    x_hp = signal.sosfilt(sos_hp, x)
    step = max(1, int(round(0.002 * fs)))
    spans = _impulses(x_hp, step, fs, cfg)
    fine_db = _block_env_db(x_hp, step, 5)
    imp_frames = np.zeros(n_frames, dtype=bool)
    for a, b in spans:
        imp_frames[int(a * fs / hop) : int(math.ceil(b * fs / hop)) + 1] = True
    return _Analysis(
        e_db, e_vowel_db, harm, f0_track, imp_frames, tuple(spans), steady, fine_db, step / fs
    )


def _steady_tones(
    pp: np.ndarray,
    floor_p: np.ndarray,
    pos: np.ndarray,
    teeth: np.ndarray,
    cfg: CommandDetectorConfig,
) -> np.ndarray:
    """Frames inside a steady harmonic sound: a power tool's motor, a reversing beeper.

    The whitened spectrum's *median over time* in a ``steady_window_s`` window keeps what is
    there most of the time: a motor's harmonic lines do, a voice's do not (they glide, and
    syllables leave gaps). The harmonic comb on that median spectrum, as a z-score against the
    same statistic elsewhere in the track, marks windows holding a steady tone.
    """
    n = pp.shape[0]
    hop = cfg.hop_s
    half = max(1, int(round(0.5 * cfg.steady_window_s / hop)))
    step = max(1, int(round(cfg.steady_step_s / hop)))
    centres = np.arange(0, n, step)
    dec = np.arange(0, n, 4)  # every 4th frame: a median over 1.5 s needs no more
    s = (10.0 * np.log10(1.0 + pp[dec] / floor_p[dec])).astype(np.float32)
    med = np.empty((centres.shape[0], s.shape[1]), dtype=np.float32)
    for k, c in enumerate(centres):
        lo, hi = np.searchsorted(dec, [c - half, c + half + 1])
        med[k] = np.percentile(s[lo:hi], cfg.steady_percentile, axis=0)
    con = _tooth_contrasts(med, pos, cfg.contrast_clip_db)[:, teeth]
    sigma = max(0.1, 1.4826 * float(np.median(np.abs(con - np.median(con)))))
    z = _comb_scores(med, pos, teeth, cfg.contrast_clip_db).max(axis=1) / sigma
    out = np.zeros(n, dtype=bool)
    for j in np.flatnonzero(z >= cfg.steady_threshold):
        at = int(centres[j])
        out[max(0, at - step // 2) : min(n, at + step - step // 2)] = True
    return out


def _frames_power(
    x: np.ndarray, sample_rate: int, win_s: float, hop: int, n_frames: int
) -> tuple[np.ndarray, float]:
    """Power spectra of Hann-windowed frames centred on ``k * hop``; also the bin spacing."""
    n_win = max(16, int(round(win_s * sample_rate)))
    nfft = 1 << (n_win - 1).bit_length()
    half = n_win // 2
    need = (n_frames - 1) * hop + n_win
    right = max(0, need - half - x.shape[0])
    xp = np.pad(x, (half, right), mode="reflect" if x.shape[0] > max(half, right) else "constant")
    view = sliding_window_view(xp, n_win)[::hop][:n_frames]
    w = np.hanning(n_win + 2)[1:-1].astype(np.float32)
    spec = sp_fft.rfft(view * w, n=nfft, axis=1)
    p = spec.real**2 + spec.imag**2
    return p.astype(np.float32, copy=False), sample_rate / nfft


def _noise_floor(p: np.ndarray, block: int, span_blocks: int, percentile: float) -> np.ndarray:
    """Per-frame, per-bin mean noise power.

    The median over each block is robust to the short events riding on the noise; for
    Gaussian noise a bin's power is exponentially distributed, whose median is ln 2 times its
    mean, hence the division. Across blocks a low running percentile keeps a power tool running
    for several seconds, or a raised voice, out of the floor.
    """
    n, nb = p.shape
    n_blocks = max(1, n // block)  # the last block takes the remainder (a short one is noisy)
    med = np.empty((n_blocks, nb), dtype=np.float32)
    for b in range(n_blocks):
        med[b] = np.median(p[b * block : n if b == n_blocks - 1 else (b + 1) * block], axis=0)
    med /= np.float32(math.log(2.0))
    if n_blocks > 1 and span_blocks > 1:
        size = min(span_blocks, n_blocks) | 1
        med = ndimage.percentile_filter(med, percentile, size=(size, 1), mode="nearest")
    tiny = np.float32(max(float(med.max()) * 1e-12, 1e-30))
    med = np.maximum(med, tiny)
    return med[np.minimum(np.arange(n) // block, n_blocks - 1)]


def _comb(cfg: CommandDetectorConfig, df: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """F0 grid, fractional bin positions of half-harmonics (n_f0 x 2K+1) and a tooth mask."""
    n_f0 = int(math.floor(math.log(cfg.f0_max_hz / cfg.f0_min_hz) / math.log1p(cfg.f0_step))) + 1
    f0 = cfg.f0_min_hz * (1.0 + cfg.f0_step) ** np.arange(n_f0)
    k_max = cfg.max_harmonics
    j = np.arange(1, 2 * k_max + 2)  # half-harmonic index: position j * f0 / 2
    pos = (f0[:, None] * j[None, :] / 2.0) / df
    n_teeth = np.clip(np.floor(cfg.harmonic_max_hz / f0), 2, k_max).astype(int)
    teeth = np.arange(1, k_max + 1)[None, :] <= n_teeth[:, None]
    return f0, pos, teeth


def _tooth_contrasts(s: np.ndarray, pos: np.ndarray, clip_db: float) -> np.ndarray:
    """Clipped harmonic-minus-between contrast per frame, F0 and tooth (n x n_f0 x K)."""
    n_bins = s.shape[1]
    i0 = np.clip(np.floor(pos).astype(np.int64), 0, n_bins - 2)
    w = np.clip(pos - i0, 0.0, 1.0).astype(np.float32)
    vals = s[:, i0] * (1.0 - w) + s[:, i0 + 1] * w  # (n, n_f0, 2K+1)
    harm = vals[:, :, 1::2]  # j = 2, 4, ...: the harmonics k = 1..K
    between = 0.5 * (vals[:, :, 0:-1:2] + vals[:, :, 2::2])  # j = 1, 3, ... either side
    return np.clip(harm - between, -clip_db, clip_db)


def _comb_scores(s: np.ndarray, pos: np.ndarray, teeth: np.ndarray, clip_db: float) -> np.ndarray:
    """Sum of tooth contrasts / sqrt(teeth) per frame and F0 (n x n_f0)."""
    norm = np.sqrt(teeth.sum(axis=1)).astype(np.float32)
    out = np.empty((s.shape[0], pos.shape[0]), dtype=np.float32)
    chunk = 256
    for c0 in range(0, s.shape[0], chunk):
        con = _tooth_contrasts(s[c0 : c0 + chunk], pos, clip_db)
        out[c0 : c0 + chunk] = (con * teeth).sum(axis=2) / norm
    return out


def _block_env_db(x: np.ndarray, step: int, smooth: int = 1) -> np.ndarray:
    """Power envelope (dB) of ``x`` on blocks of ``step`` samples, averaged over ``smooth``."""
    m = x.shape[0] // step
    e = np.mean(np.square(x[: m * step], dtype=np.float64).reshape(m, step), axis=1)
    if smooth > 1:
        e = ndimage.uniform_filter1d(e, smooth, mode="nearest")
    return 10.0 * np.log10(np.maximum(e, 1e-20))


def _decays_like_a_strike(
    env: np.ndarray,
    smooth: np.ndarray,
    peak: int,
    decay_n: int,
    dt: float,
    cfg: CommandDetectorConfig,
) -> bool:
    """Whether the sound peaking at ``peak`` (2 ms steps) decays like a struck object.

    It must fall by ``impulse_decay_db`` within ``impulse_decay_s``, steadily (at least
    ``impulse_decay_rate_db_s`` all the way: a ring decays exponentially, a vowel holds its
    level and then stops), and nothing may be louder until then (a vowel's first glottal pulse
    is never its loudest).
    """
    seg = smooth[peak : peak + decay_n + 1]
    fallen = np.flatnonzero(seg <= seg[0] - cfg.impulse_decay_db)
    if fallen.size == 0:
        return False
    f = int(fallen[0])
    bound = seg[0] - cfg.impulse_decay_rate_db_s * dt * np.arange(f + 1) + 1.5
    loudest = env[peak] >= float(np.max(env[peak : peak + f + 1])) - 1e-6
    return loudest and bool(np.all(seg[: f + 1] <= bound))


def _impulses(
    x_hp: np.ndarray, step: int, fs: int, cfg: CommandDetectorConfig
) -> list[tuple[float, float]]:
    """Hammer strikes as (attack, end of ring) times in seconds.

    A strike rises by ``impulse_rise_db`` within ``impulse_rise_s`` over the level before it
    (which must not itself be climbing, as within a vowel's onset), then decays like one
    (:func:`_decays_like_a_strike`). Within a just-ended ring half the rise suffices. Its ring
    lasts until the envelope is back within ``impulse_end_db`` of the floor or rises again by
    3 dB (something else starts), at most ``impulse_max_mask_s``.
    """
    env = _block_env_db(x_hp, step)
    smooth = _block_env_db(x_hp, step, 5)
    dt = step / fs
    m = env.shape[0]
    # Floor of the envelope: block medians, then the median over the span.
    block = max(1, int(round(cfg.noise_block_s / dt)))
    n_blocks = max(1, m // block)
    med = np.array(
        [
            np.median(env[b * block : m if b == n_blocks - 1 else (b + 1) * block])
            for b in range(n_blocks)
        ]
    )
    span = max(1, int(round(cfg.noise_span_s / cfg.noise_block_s)))
    if n_blocks > 1 and span > 1:
        med = ndimage.median_filter(med, size=min(span, n_blocks) | 1, mode="nearest")
    lag = max(1, int(round(cfg.impulse_rise_s / dt)))
    # The level before the attack: the mean power over impulse_pre_s ending impulse_rise_s
    # before it. A mean, not a minimum: between the glottal pulses of a low voice the 2 ms
    # envelope dips deeply, and each pulse would look like an attack from such a dip.
    pre = max(1, int(round(cfg.impulse_pre_s / dt)))
    power = np.concatenate([[0.0], np.cumsum(10.0 ** (env / 10.0))])
    # A strike comes out of a steady (or decaying) level; a vowel's later pulses come out of
    # its own rising start, so the pre-window must not be louder than the one before it.
    before = np.full(m, np.inf)
    if m > 2 * pre + lag:
        idx = np.arange(2 * pre + lag, m)
        mean = (power[idx - lag] - power[idx - lag - pre]) / pre
        mean2 = (power[idx - lag - pre] - power[idx - lag - 2 * pre]) / pre
        level = 10.0 * np.log10(np.maximum(mean, 1e-20))
        climbing = level > 10.0 * np.log10(np.maximum(mean2, 1e-20)) + 3.0
        before[idx] = np.where(climbing, np.inf, level)
    rise = env - before
    # Inside a ring the next strike starts from the ring's level, not the floor: there half
    # the rise suffices.
    rises = np.flatnonzero(rise >= 0.5 * cfg.impulse_rise_db)
    decay_n = max(2, int(round(cfg.impulse_decay_s / dt)))
    max_n = max(1, int(round(cfg.impulse_max_mask_s / dt)))
    spans: list[tuple[float, float]] = []
    last_stop = -max_n
    i = 0
    while i < rises.shape[0]:
        a = int(rises[i])
        if rise[a] < cfg.impulse_rise_db and a - last_stop > 3 * lag:
            i += 1
            continue
        if a + decay_n >= m:
            break
        peak = a + int(np.argmax(env[a : a + lag + 1]))
        if not _decays_like_a_strike(env, smooth, peak, decay_n, dt, cfg):
            i += 1
            continue
        lim = min(m, peak + max_n)
        tail = smooth[peak:lim]
        floor = float(med[min(peak // block, n_blocks - 1)])
        stop = lim
        run_min = float(tail[0])
        for j in range(1, tail.shape[0]):
            v = float(tail[j])
            if v <= floor + cfg.impulse_end_db:
                stop = peak + j
                break
            if v > run_min + 3.0:  # rising again: something else (a vowel?) starts here
                stop = peak + int(np.argmin(tail[:j]))
                break
            run_min = min(run_min, v)
        spans.append((max(0, a - lag) * dt, stop * dt))
        last_stop = stop
        i = int(np.searchsorted(rises, stop))
    return spans


# --------------------------------------------------------------------------------------------
# Decisions


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """``[start, stop)`` index pairs of the True runs of a boolean array."""
    d = np.diff(np.concatenate([[0], mask.astype(np.int8), [0]]))
    return list(zip(np.flatnonzero(d == 1).tolist(), np.flatnonzero(d == -1).tolist(), strict=True))


@dataclass(frozen=True)
class _Run:
    start: int
    stop: int
    strong: bool
    f0: float
    ringing: bool  # sudden attack, then only decay: skipped where it leads into an utterance


def _ring_shaped(e_db: np.ndarray, fall_db: float, hop_s: float, peak_within_s: float) -> bool:
    """Loudest within ``peak_within_s`` of its start, then falling >= 1 dB per 10 ms to the end
    by at least ``fall_db``: the level course of a struck object's ring.

    The strike detector misses strikes that land in the ring of another one; such a ring, if
    it happens to look weakly harmonic, must not pass for a syllable. (An exponential ring with
    an amplitude time constant under ~85 ms falls at least that fast.) A short, fast vowel can
    fall as fast, but it takes a few glottal cycles to reach its peak.
    """
    peak = int(np.argmax(e_db))
    if peak * hop_s > peak_within_s + 1e-9 or e_db.shape[0] < peak + 4:
        return False
    if e_db[peak] - e_db[-1] < fall_db:
        return False
    t = np.arange(e_db.shape[0] - peak) * (hop_s / 0.01)
    return bool(np.all(e_db[peak:] <= e_db[peak] - t + 1.0))


def _ring_like(e_db: np.ndarray, fall_db: float, hop_s: float) -> bool:
    """A looser :func:`_ring_shaped` for runs leading into an utterance: loudest within 50 ms of
    its start, never louder again (0.5 dB beats allowed), and ``fall_db`` down at its end with
    its second half at least 3 dB below its first: a slowly ringing strike, not a syllable
    (syllables rise to a vowel and hold it)."""
    peak = int(np.argmax(e_db))
    n = e_db.shape[0]
    if peak * hop_s > 0.05 + 1e-9 or n < peak + 4 or e_db[peak] - e_db[-1] < fall_db:
        return False
    after = e_db[peak + 1 :]
    halves = float(np.mean(e_db[: n // 2])) - float(np.mean(e_db[n // 2 :]))
    return bool(np.all(after <= e_db[peak] + 0.5)) and halves >= 3.0


def _attack_s(an: _Analysis, start_s: float, stop_s: float) -> float:
    """Rise time of a run's sound: from 15 dB to 6 dB below its peak, on the 10 ms level.

    A struck object starts at full strength (the smoothing stretches its step to a few ms;
    beating modes may put the very peak later, hence the -6 dB point); a voice builds up over
    glottal cycles, so even an abrupt vowel takes longer.
    """
    dt = an.fine_step_s
    lo = max(0, int((start_s - 0.04) / dt))  # the 25/64 ms frames start a run a little late
    hi = min(an.fine_db.shape[0], int(stop_s / dt) + 1)
    seg = an.fine_db[lo:hi]
    if seg.size < 3:
        return math.inf
    pk = int(np.argmax(seg))
    below = np.flatnonzero(seg[:pk] < seg[pk] - 15.0)
    if below.size == 0:
        return math.inf  # no clear rise inside the window: not an attack
    up = below[-1] + int(np.flatnonzero(seg[below[-1] : pk + 1] >= seg[pk] - 6.0)[0])
    return float(up - below[-1]) * dt


def _n_syllables(e_db: np.ndarray, dip_db: float, distance: int) -> int:
    """Level peaks in a voiced run separated by dips of at least ``dip_db``.

    The level is that of the first-formant band, where vowels are loud and stop bursts are not
    (a /g/ before its vowel is no syllable), and it is not smoothed: a 30 ms flap between
    syllables ("got it") is a dip of 1-2 frames. Prominence is tested first and spacing second
    (``scipy.signal.find_peaks`` does it the other way round, so a small bump near a strong
    vowel could hide a weak syllable).
    """
    peaks, _ = signal.find_peaks(np.concatenate([[-np.inf], e_db, [-np.inf]]), prominence=dip_db)
    kept: list[int] = []
    for p in sorted(peaks.tolist(), key=lambda i: -e_db[i - 1]):
        if all(abs(p - q) >= distance for q in kept):
            kept.append(p)
    return len(kept)


def _candidates(an: _Analysis, cfg: CommandDetectorConfig) -> list[CommandCandidate]:
    """Voiced runs grouped into candidate utterances, tested and scored, best first."""
    hop = cfg.hop_s
    loud = (an.e_db >= cfg.energy_threshold_db) & ~an.imp_frames
    strong = loud & (an.harm >= cfg.harmonicity_threshold)
    # A weak syllable is somewhat harmonic, or loud where vowels are (F1) and a little
    # harmonic: a short vowel under a steep pitch fall smears its harmonics.
    vowel_like = (an.e_vowel_db >= cfg.vowel_level_db) & (an.harm >= cfg.vowel_harmonicity)
    weak = loud & ((an.harm >= cfg.weak_harmonicity_threshold) | vowel_like)
    weak = ndimage.binary_closing(weak, structure=np.ones(2, dtype=bool)) & ~an.imp_frames
    min_run = max(1, int(round(cfg.min_run_s / hop)))
    max_run = int(round(cfg.max_run_s / hop))
    gap = int(round(cfg.max_gap_s / hop))
    lead_gap = int(round(cfg.max_lead_gap_s / hop))
    steady: list[tuple[int, int]] = []
    runs: list[_Run] = []
    for r0, r1 in _runs(weak):
        # A run that starts on a falling slope starts in the tail of something louder before
        # it (a strike's ring): a syllable starts where its level rises.
        e = an.e_db[r0:r1]
        k = 0
        while k + 1 < e.shape[0] and e[k + 1] < e[k]:
            k += 1
        if k >= 2 and e[0] - e[k] >= 3.0:
            r0 += k
        if r1 - r0 > max_run:
            steady.append((r0, r1))
        elif r1 - r0 >= min_run and not (
            float(an.harm[r0:r1].max()) < cfg.ring_harmonicity
            and _ring_shaped(an.e_db[r0:r1], cfg.ring_fall_db, hop, hop)
        ):
            f0s = an.f0[r0:r1][an.harm[r0:r1] >= cfg.weak_harmonicity_threshold]
            f0 = float(np.median(f0s)) if f0s.size else math.nan  # nan: vowel-like only
            # Before the first syllable a run must not even look like a slow ring (a strike
            # the detector missed: within another's ring, or ringing too long to qualify).
            ringing = (
                float(an.harm[r0:r1].max()) < cfg.ring_harmonicity
                and _ring_like(an.e_db[r0:r1], cfg.ring_fall_db, hop)
                and _attack_s(an, r0 * hop, r1 * hop) <= cfg.ring_attack_s
            )
            runs.append(_Run(r0, r1, bool(strong[r0:r1].any()), f0, ringing))

    # Clusters of runs with small gaps; a weak run joins a strong one's cluster only (and,
    # before the first strong run, only if harmonic, close and at a similar pitch: a stray weak
    # run there would move the onset).
    clusters: list[list[_Run]] = []
    current: list[_Run] = []
    for r in runs:
        # A run that is only vowel-like (no pitch) must be close to its neighbour.
        allowed = lead_gap if math.isnan(r.f0) or (current and math.isnan(current[-1].f0)) else gap
        if current and r.start - current[-1].stop > allowed:
            clusters.append(current)
            current = []
        current.append(r)
    if current:
        clusters.append(current)
    groups: list[list[_Run]] = []
    for cl in clusters:
        strong_runs = [k for k, r in enumerate(cl) if r.strong]
        if not strong_runs:
            continue
        # A ringing "syllable" (sudden attack, then only decay) leading into a real one is a
        # strike the detector missed.
        first = next((k for k in strong_runs if not cl[k].ringing), strong_runs[0])
        k = first
        while k > 0:
            prev, nxt = cl[k - 1], cl[k]
            ratio = max(prev.f0, nxt.f0) / max(1e-6, min(prev.f0, nxt.f0))
            close = nxt.start - prev.stop <= lead_gap and ratio <= cfg.lead_f0_ratio
            if not close or prev.ringing:
                break  # (a nan ratio, from a run without pitch, is not close either)
            k -= 1
        groups.append(cl[k:])

    dist = max(1, int(round(cfg.min_syllable_distance_s / hop)))
    out: list[CommandCandidate] = []
    for g in groups:
        a, b = g[0].start, g[-1].stop
        n_syl = 0
        vmask = np.zeros(an.harm.shape[0], dtype=bool)
        for r in g:
            level = an.e_vowel_db[r.start : r.stop]
            n_syl += max(1, _n_syllables(level, cfg.syllable_dip_db, dist))
            vmask[r.start : r.stop] = True
        hv = an.harm[vmask]
        score = float(np.minimum(hv, cfg.harmonicity_cap).sum()) * hop
        span_s = (b - a) * hop
        reason = ""
        if (
            any(s0 - gap < b and a < s1 + gap for s0, s1 in steady)
            or an.steady[max(0, a - gap) : b + gap].any()
        ):
            reason = "next to steady tonal noise (a power tool?)"
        elif n_syl < cfg.min_syllables:
            reason = f"only {n_syl} syllable{'s' if n_syl != 1 else ''}"
        elif span_s < cfg.min_utterance_s:
            reason = f"too short ({span_s:.2f} s)"
        elif span_s > cfg.max_utterance_s:
            reason = f"too long ({span_s:.2f} s)"
        elif score < cfg.min_score:
            reason = f"too weakly voiced (score < {cfg.min_score:g})"
        out.append(
            CommandCandidate(
                onset_s=a * hop,
                start_s=a * hop,
                end_s=b * hop,
                n_syllables=n_syl,
                voiced_s=float(vmask.sum()) * hop,
                harmonicity=float(hv.mean()),
                f0_hz=float(np.median(an.f0[vmask & (an.harm >= cfg.weak_harmonicity_threshold)])),
                score=score,
                plausible=not reason,
                reason=reason,
            )
        )
    out.sort(key=lambda c: (-c.score, c.start_s))
    return out


def _refine_onset(
    x: np.ndarray, fs: int, start_s: float, cfg: CommandDetectorConfig, an: _Analysis
) -> float:
    """Onset (s) of the utterance whose first voiced frame is at ``start_s``.

    The 10 ms voicing frames (64 ms windows) only bracket the onset; this walks down the
    utterance's rising edge on a 1 ms envelope (see :func:`_walk_back`) against the floor of
    the envelope in the ``onset_floor_s`` before it, with strike rings blocked.
    """
    lo = max(0, int((start_s - cfg.onset_floor_s - cfg.onset_lookback_s) * fs))
    hi = min(x.shape[0], int((start_s + 0.1) * fs))
    seg = x[lo:hi].astype(np.float64)
    band_hi = min(cfg.onset_band_hz[1], 0.45 * fs)
    sos = signal.butter(4, [cfg.onset_band_hz[0], band_hi], "bandpass", fs=fs, output="sos")
    y = signal.sosfiltfilt(sos, seg, padlen=min(seg.shape[0] - 1, int(0.05 * fs)))
    step = max(1, int(round(0.001 * fs)))
    n_s = max(3, int(round(cfg.onset_smooth_s * fs)))
    kernel = np.hanning(n_s + 2)[1:-1]
    env = signal.fftconvolve(y**2, kernel / kernel.sum(), mode="same")[::step]
    env = 10.0 * np.log10(np.maximum(env, 1e-20))
    dt = step / fs
    t_env = lo / fs + np.arange(env.shape[0]) * dt
    in_imp = np.zeros(env.shape[0], dtype=bool)
    spans = [(a, b) for a, b in an.imp_spans_s if b >= t_env[0] and a <= t_env[-1]]
    for a, b in spans:
        in_imp |= (t_env >= a) & (t_env < b)
    # Local floor: the median envelope before the lookback zone, strikes excluded.
    ref = t_env < start_s - cfg.onset_lookback_s
    ref_vals = env[ref & ~in_imp]
    if ref_vals.size < 50:
        ref_vals = env[ref] if ref.sum() >= 50 else env
    floor = float(np.median(ref_vals))
    low = floor + cfg.onset_low_db
    bridge_hi = floor + cfg.onset_bridge_db
    # A strike's ring may still be above this envelope's floor where the strike mask ended:
    # it ends here where it reaches the low threshold or where the envelope rises again.
    smooth = ndimage.uniform_filter1d(env, max(1, int(round(0.005 / (step / fs)))), mode="nearest")
    # Start inside the utterance: the first voiced frame's 64 ms window may begin before it.
    i_start = min(int(np.searchsorted(t_env, start_s)), env.shape[0] - 1)
    ahead = np.flatnonzero(smooth[i_start:] >= bridge_hi)
    if ahead.size:
        i_start += int(ahead[0])
    for _, b in spans:
        j = int(np.searchsorted(t_env, b))
        if j >= i_start:
            continue
        run_min, arg = float(smooth[j]), j
        while j < i_start and smooth[j] > low:
            if smooth[j] < run_min:
                run_min, arg = float(smooth[j]), j
            elif smooth[j] > run_min + 3.0:
                j = arg
                break
            j += 1
        in_imp[int(np.searchsorted(t_env, b)) : j] = True
    i = int(np.clip(i_start, 0, env.shape[0] - 1))
    earliest = int(np.searchsorted(t_env, start_s - cfg.onset_lookback_s))
    bridge = max(1, int(round(cfg.onset_bridge_s / dt)))
    i = _walk_back(smooth, in_imp, i, earliest, low, bridge_hi, bridge, cfg.onset_rise_db)
    return float(t_env[i])


def _walk_back(
    env: np.ndarray,
    blocked: np.ndarray,
    i: int,
    earliest: int,
    low: float,
    loud: float,
    bridge: int,
    rise_db: float,
) -> int:
    """Index where the rising edge that ``env[i]`` sits on begins, walking back in time.

    The walk stops at the floor (``env < low``), at a blocked (strike) sample, at ``earliest``,
    or where the envelope rises again by ``rise_db`` over its minimum so far (an earlier event:
    the onset is then that minimum). Two exceptions let it continue: a dip below the floor of at
    most ``bridge`` samples after something ``loud`` (a stop burst before its vowel), and an
    earlier event that is itself a burst (it starts from the floor within ``bridge`` samples).
    """
    while True:
        run_min, arg = float(env[i]), i
        reason = "earliest"
        while i > earliest:
            if blocked[i - 1]:
                reason = "blocked"
                break
            v = float(env[i - 1])
            if v < low:
                reason = "floor"
                break
            if v > run_min + rise_db:
                reason = "rise"
                break
            i -= 1
            if v < run_min:
                run_min, arg = v, i
        if reason == "floor":
            j0 = max(earliest, i - bridge)
            burst = np.flatnonzero((env[j0:i] >= loud) & ~blocked[j0:i])
            if burst.size:
                i = j0 + int(burst[-1])
                continue
            return i
        if reason == "rise":
            k = i - 1
            while k > earliest and not blocked[k - 1] and env[k - 1] >= low and arg - k < bridge:
                k -= 1
            if arg - k < bridge and k > earliest and env[k - 1] < low and env[k:arg].max() >= loud:
                return k
            return arg
        return i
