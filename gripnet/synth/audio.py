"""Synthetic construction-site audio with a spoken release command, for labelling tests.

Section 3.2.3 of the paper labels each 60 s demonstration by the moment the receiver says a
short multi-syllable word ("okay", "I got it"); the release moment is 0.25 s earlier. To test
the command detector and to give synthetic recordings a realistic audio track, this module
builds such tracks from simple physical and phonetic models rather than from "noise with a
step", so that the detector is exercised on the cues real speech and real sites present:

* **site background** -- brown (1/f^2) and pink (1/f) noise for distant machinery and wind,
  plus the hum of a generator set (50 or 60 Hz with harmonics and a wandering frequency),
  all under a slowly varying level;
* **hammer strikes** -- single bursts with a sharp attack: a broadband click plus two to four
  damped resonances ringing for a few tens of milliseconds, at random times, some of them close
  to the command;
* **power tool** (optional) -- seconds of motor harmonics (90-240 Hz fundamental, i.e. inside
  the voice F0 range) plus modulated broadband noise, with spin-up and spin-down: a periodic,
  loud distractor that only its duration and stationarity tell apart from speech;
* **the command** -- a formant-synthesised utterance: a Rosenberg glottal pulse train with a
  per-speaker F0, a pitch accent and declination contour, jitter and shimmer, aspiration noise,
  filtered by a cascade of time-varying formant resonators that glide between vowel targets
  (e.g. /o/ -> /eI/ for "okay"), with stop closures and release bursts between syllables.

Signal-to-noise ratio (``snr_db``) is defined as::

    SNR = 20 log10( active_rms(utterance) / rms(background around the utterance) )

where ``active_rms`` is the RMS over the utterance's 10 ms frames within 30 dB of its loudest
frame (so stop closures and the silent tail do not dilute it; see :func:`active_rms`), and the
background RMS is taken over the stationary site background (coloured noise + hum, without the
hammer strikes or the power tool) from 1 s before the command onset to 1 s after it. Hammer
strikes and the power tool come on top, at their own levels relative to the background.

Everything is deterministic given the ``numpy.random.Generator`` passed in; a 60 s track at
16 kHz takes well under 0.5 s to make.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy import signal

__all__ = [
    "DEFAULT_SAMPLE_RATE",
    "DEFAULT_SNR_DB",
    "WORDS",
    "SpeakerVoice",
    "SynthAudio",
    "Utterance",
    "active_rms",
    "scale_to_snr",
    "synth_handover_audio",
    "synth_impulse",
    "synth_power_tool",
    "synth_site_background",
    "synth_utterance",
]

DEFAULT_SAMPLE_RATE = 16000

# A receiver speaking up at a voice recorder on site: the command is about 10 dB above the
# local background by the definition above (raised voice at ~0.5 m against ~75 dBA machinery).
# The benchmark (scripts/bench_command_detection.py) also covers 5, 0 and -5 dB.
DEFAULT_SNR_DB = 10.0

# Words the paper's receivers might say; each is two or more syllables.
WORDS = ("okay", "got it", "i got it", "all right")

# Formant targets F1, F2, F3 in Hz of an adult male voice (after Hillenbrand et al. 1995 and
# approximant data); speakers scale them by their ``formant_scale``.
_TARGETS: dict[str, tuple[float, float, float]] = {
    "o": (500.0, 910.0, 2460.0),
    "U": (470.0, 1120.0, 2430.0),
    "e": (480.0, 2090.0, 2690.0),
    "I": (430.0, 2030.0, 2680.0),
    "A": (770.0, 1330.0, 2520.0),  # as in "got"
    "O": (650.0, 1000.0, 2540.0),  # as in "all"
    "a": (750.0, 1300.0, 2500.0),  # onset of /aI/ in "I", "right"
    "l": (360.0, 900.0, 2600.0),  # dark /l/
    "r": (420.0, 1300.0, 1650.0),  # /r/: the low F3 is its signature
}
_BANDWIDTHS = (70.0, 100.0, 160.0)
# Fixed higher formants (scaled per speaker): they shape the spectrum above 3 kHz.
_HIGH_FORMANTS = ((3300.0, 250.0), (4200.0, 300.0))


@dataclass(frozen=True)
class _Phone:
    """One phone of a word: a vowel or approximant (voiced) or a stop (closure + burst)."""

    kind: str  # "vowel" | "approx" | "stop"
    dur_s: float  # vowel/approx duration, or the stop's closure duration
    start: str = ""  # formant target at the start (vowel/approx)
    end: str = ""  # formant target at the end (a diphthong glides from start to end)
    amp: float = 1.0  # relative voicing amplitude
    stress: float = 0.0  # pitch-accent weight, 0..1
    burst_hz: float = 0.0  # stop release burst: centre frequency
    burst_amp: float = 0.0  # burst RMS relative to the voiced part's active RMS
    aspiration_s: float = 0.0  # aspiration after the burst, coloured by the next vowel
    release_p: float = 1.0  # probability the stop is released at all (final /t/ often not)


def _v(start: str, end: str, dur: float, amp: float, stress: float) -> _Phone:
    return _Phone("vowel", dur, start, end, amp, stress)


def _stop(closure: float, hz: float, amp: float, asp: float, p: float = 1.0) -> _Phone:
    return _Phone("stop", closure, burst_hz=hz, burst_amp=amp, aspiration_s=asp, release_p=p)


_FINAL_T = _stop(0.06, 4500.0, 0.25, 0.03, p=0.6)
_FLAP_T = _stop(0.03, 4000.0, 0.10, 0.0)
_WORD_PHONES: dict[str, tuple[_Phone, ...]] = {
    "okay": (
        _v("o", "U", 0.15, 1.0, 0.3),
        _stop(0.065, 2300.0, 0.35, 0.04),
        _v("e", "I", 0.22, 0.9, 1.0),
    ),
    "got it": (
        _stop(0.0, 1800.0, 0.30, 0.012),
        _v("A", "A", 0.15, 1.0, 1.0),
        _FLAP_T,
        _v("I", "I", 0.10, 0.7, 0.2),
        _FINAL_T,
    ),
    "i got it": (
        _v("a", "I", 0.17, 1.0, 0.4),
        _stop(0.045, 1800.0, 0.30, 0.012),
        _v("A", "A", 0.13, 0.95, 1.0),
        _FLAP_T,
        _v("I", "I", 0.09, 0.7, 0.2),
        _FINAL_T,
    ),
    "all right": (
        _v("O", "O", 0.15, 1.0, 0.5),
        _Phone("approx", 0.06, "l", "l", 0.45),
        _Phone("approx", 0.06, "r", "r", 0.5),
        _v("a", "I", 0.20, 0.95, 1.0),
        _FINAL_T,
    ),
}
assert set(_WORD_PHONES) == set(WORDS)

_BURST_S = 0.012  # length of a stop's release burst


@dataclass(frozen=True)
class SpeakerVoice:
    """One speaker's voice, so that each synthetic user can sound like themself.

    ``f0_hz`` is the speaker's mean fundamental (adult men ~90-150 Hz, women ~165-250 Hz);
    ``f0_range_st`` the height of a pitch accent in semitones; ``jitter`` and ``shimmer`` the
    cycle-to-cycle relative perturbations of period and amplitude (a few percent in healthy
    voices); ``formant_scale`` scales all formants (shorter vocal tracts have higher formants:
    ~1.0 for men, ~1.15 for women); ``breathiness`` the aspiration noise mixed into the glottal
    source; ``rate`` the speaking rate (> 1 is faster); ``open_quotient`` the fraction of each
    glottal cycle the folds are open (a higher value gives a softer, breathier spectrum).
    """

    f0_hz: float = 120.0
    f0_range_st: float = 3.0
    jitter: float = 0.01
    shimmer: float = 0.05
    formant_scale: float = 1.0
    breathiness: float = 0.05
    rate: float = 1.0
    open_quotient: float = 0.6

    def __post_init__(self) -> None:
        checks = {
            "f0_hz": 60.0 <= self.f0_hz <= 350.0,
            "f0_range_st": 0.0 <= self.f0_range_st <= 8.0,
            "jitter": 0.0 <= self.jitter <= 0.05,
            "shimmer": 0.0 <= self.shimmer <= 0.3,
            "formant_scale": 0.8 <= self.formant_scale <= 1.4,
            "breathiness": 0.0 <= self.breathiness <= 1.0,
            "rate": 0.5 <= self.rate <= 2.0,
            "open_quotient": 0.3 <= self.open_quotient <= 0.9,
        }
        bad = [k for k, ok in checks.items() if not ok]
        if bad:
            raise ValueError(f"SpeakerVoice: out-of-range field(s) {bad} in {self!r}")

    @classmethod
    def random(cls, rng: np.random.Generator) -> SpeakerVoice:
        """A plausible adult voice, male or female with equal probability."""
        female = bool(rng.random() < 0.5)
        if female:
            f0 = rng.uniform(165.0, 240.0)
            scale = rng.uniform(1.10, 1.22)
        else:
            f0 = rng.uniform(90.0, 150.0)
            scale = rng.uniform(0.93, 1.05)
        return cls(
            f0_hz=float(f0),
            f0_range_st=float(rng.uniform(1.5, 4.5)),
            jitter=float(rng.uniform(0.004, 0.015)),
            shimmer=float(rng.uniform(0.02, 0.08)),
            formant_scale=float(scale),
            breathiness=float(rng.uniform(0.02, 0.12)),
            rate=float(rng.uniform(0.85, 1.2)),
            open_quotient=float(rng.uniform(0.5, 0.7)),
        )


@dataclass(frozen=True)
class Utterance:
    """A synthesised command, starting exactly at its first non-zero sample.

    ``waveform`` is scaled to ``active_rms == 1``; ``syllable_spans_s`` are the vowel nuclei
    (start, end) relative to the first sample.
    """

    waveform: np.ndarray
    sample_rate: int
    word: str
    speaker: SpeakerVoice
    syllable_spans_s: tuple[tuple[float, float], ...]

    @property
    def duration_s(self) -> float:
        return self.waveform.shape[0] / self.sample_rate


@dataclass(frozen=True)
class SynthAudio:
    """A synthetic demonstration audio track and its ground truth.

    ``command_s`` is the exact time of the utterance's first non-zero sample (``None`` for a
    track without a command); ``impulse_times_s`` the hammer strikes' attack times;
    ``tool_spans_s`` the power-tool segments; ``gain`` the factor applied at the end to keep
    the waveform within [-1, 1] (already included in the waveform).
    """

    waveform: np.ndarray
    sample_rate: int
    command_s: float | None
    utterance_end_s: float | None
    word: str | None
    speaker: SpeakerVoice | None
    snr_db: float
    impulse_times_s: tuple[float, ...]
    tool_spans_s: tuple[tuple[float, float], ...]
    syllable_spans_s: tuple[tuple[float, float], ...] = field(default=())
    gain: float = 1.0

    @property
    def duration_s(self) -> float:
        return self.waveform.shape[0] / self.sample_rate


# --------------------------------------------------------------------------------------------
# Levels


def active_rms(x: np.ndarray, sample_rate: int, *, range_db: float = 30.0) -> float:
    """RMS over the 10 ms frames of ``x`` whose energy is within ``range_db`` of the loudest.

    This is the level of speech while it is active (in the spirit of ITU-T P.56): pauses,
    closures and silent padding do not lower it, so an SNR defined with it does not depend on
    how much silence surrounds the word.
    """
    x = np.asarray(x, dtype=np.float64)
    hop = max(1, int(round(0.01 * sample_rate)))
    n = x.shape[0] // hop
    if n == 0:
        return float(np.sqrt(np.mean(x**2))) if x.size else 0.0
    energy = np.mean(x[: n * hop].reshape(n, hop) ** 2, axis=1)
    top = float(energy.max())
    if top <= 0.0:
        return 0.0
    keep = energy >= top * 10.0 ** (-range_db / 10.0)
    return float(np.sqrt(np.mean(energy[keep])))


def scale_to_snr(
    utterance: np.ndarray, noise: np.ndarray, snr_db: float, sample_rate: int
) -> np.ndarray:
    """``utterance`` scaled so that its :func:`active_rms` is ``snr_db`` above ``rms(noise)``.

    ``noise`` is the background the utterance will be heard against (by this module's
    convention, the 2 s of stationary background around the command).
    """
    level = active_rms(utterance, sample_rate)
    noise_rms = float(np.sqrt(np.mean(np.asarray(noise, dtype=np.float64) ** 2)))
    if level <= 0.0:
        raise ValueError("scale_to_snr: the utterance is silent")
    return np.asarray(utterance, dtype=np.float64) * (noise_rms * 10.0 ** (snr_db / 20.0) / level)


# --------------------------------------------------------------------------------------------
# Helpers


def _smooth_noise(rng: np.random.Generator, n: int, knot_step: int) -> np.ndarray:
    """Zero-mean, unit-std noise varying smoothly over ``knot_step`` samples (linear knots)."""
    n_knots = n // knot_step + 2
    knots = rng.standard_normal(n_knots)
    out = np.interp(np.arange(n) / knot_step, np.arange(n_knots), knots)
    std = float(out.std())
    return (out - out.mean()) / std if std > 0 else out


def _hann_smooth(x: np.ndarray, length: int) -> np.ndarray:
    if length < 3:
        return x
    k = np.hanning(length + 2)[1:-1]
    k /= k.sum()
    return np.convolve(x, k, mode="same")


def _unit_rms(x: np.ndarray) -> np.ndarray:
    r = float(np.sqrt(np.mean(x**2)))
    return x / r if r > 0 else x


# --------------------------------------------------------------------------------------------
# The command


def _formant_filter(
    source: np.ndarray, tracks: np.ndarray, bandwidths: np.ndarray, sample_rate: int
) -> np.ndarray:
    """Cascade of two-pole resonators whose frequencies follow ``tracks`` (n_formants x n).

    Coefficients are updated every 2.5 ms; the filters' output history carries across blocks,
    so the recursion is that of a genuinely time-varying resonator (no clicks at updates).
    Each resonator has unit gain at DC, as in Klatt's cascade synthesiser.
    """
    block = max(1, int(round(0.0025 * sample_rate)))
    y = source.astype(np.float64)
    n = y.shape[0]
    for f_track, bw in zip(tracks, bandwidths, strict=True):
        out = np.empty(n)
        y1 = y2 = 0.0
        r = math.exp(-math.pi * bw / sample_rate)
        for s in range(0, n, block):
            e = min(n, s + block)
            f = float(f_track[s:e].mean())
            a1 = -2.0 * r * math.cos(2.0 * math.pi * f / sample_rate)
            a2 = r * r
            g = 1.0 + a1 + a2
            zi = np.array([-a1 * y1 - a2 * y2, -a2 * y1])
            seg, _ = signal.lfilter([g], [1.0, a1, a2], y[s:e], zi=zi)
            out[s:e] = seg
            y1 = float(seg[-1])
            y2 = float(seg[-2]) if e - s >= 2 else y1
        y = out
    return y


def synth_utterance(
    rng: np.random.Generator,
    word: str | None = None,
    speaker: SpeakerVoice | None = None,
    sample_rate: int = DEFAULT_SAMPLE_RATE,
) -> Utterance:
    """Formant-synthesise ``word`` (one of :data:`WORDS`; random if ``None``) for ``speaker``.

    The result starts at its first non-zero sample and is scaled to an active RMS of 1.
    """
    if word is None:
        word = WORDS[int(rng.integers(len(WORDS)))]
    if word not in _WORD_PHONES:
        raise ValueError(f"unknown command word {word!r}; expected one of {WORDS}")
    if speaker is None:
        speaker = SpeakerVoice.random(rng)
    fs = sample_rate
    phones = _WORD_PHONES[word]
    scale = speaker.formant_scale

    # 1. Timeline: sample ranges of voicing, bursts and aspiration, formant/F0 breakpoints.
    lead = 0.03  # room for the smoothing kernels before the first phone
    t = lead
    voiced_steps: list[tuple[float, float, float]] = []  # (start, end, amplitude)
    asp_steps: list[tuple[float, float]] = []
    bursts: list[tuple[float, float, float]] = []  # (time, centre Hz, relative amplitude)
    f_knots: list[tuple[float, tuple[float, float, float]]] = []
    f0_knots: list[tuple[float, float]] = []
    nuclei: list[tuple[float, float]] = []
    vowel_index = 0
    n_vowels = sum(p.kind == "vowel" for p in phones)
    for phone in phones:
        dur = phone.dur_s * rng.uniform(0.85, 1.15) / speaker.rate
        if phone.kind == "stop":
            t += dur
            if rng.random() < phone.release_p:
                bursts.append((t, phone.burst_hz * rng.uniform(0.85, 1.15), phone.burst_amp))
                t += _BURST_S
                if phone.aspiration_s > 0:
                    asp = phone.aspiration_s * rng.uniform(0.7, 1.3)
                    asp_steps.append((t, t + asp))
                    t += asp
            continue
        start_f = np.array(_TARGETS[phone.start]) * scale
        end_f = np.array(_TARGETS[phone.end]) * scale
        jit = rng.uniform(0.95, 1.05, size=3)
        f_knots.append((t, tuple(start_f * jit)))
        f_knots.append((t + dur, tuple(end_f * jit)))
        voiced_steps.append((t, t + dur, phone.amp * rng.uniform(0.9, 1.1)))
        if phone.kind == "vowel":
            nuclei.append((t, t + dur))
            # Pitch: declination over the word plus an accent on stressed syllables.
            decl = 1.5 - 3.0 * vowel_index / max(1, n_vowels - 1)
            accent = phone.stress * speaker.f0_range_st * rng.uniform(0.7, 1.2)
            f0_knots.append((t + 0.3 * dur, decl + accent))
            vowel_index += 1
        t += dur
    end_t = t
    if not f_knots:
        raise AssertionError(f"word {word!r} has no voiced phone")
    tail = 0.04
    n = int(math.ceil((end_t + tail) * fs))
    time = np.arange(n) / fs

    def step(spans: list[tuple[float, float]] | list[tuple[float, float, float]]) -> np.ndarray:
        out = np.zeros(n)
        for span in spans:
            a = span[2] if len(span) == 3 else 1.0
            out[int(round(span[0] * fs)) : int(round(span[1] * fs))] = a
        return out

    voice_env = _hann_smooth(step(voiced_steps), int(0.02 * fs))
    asp_env = _hann_smooth(step(asp_steps), int(0.008 * fs))

    # 2. Formant tracks (interpolated through consonants, then smoothed: coarticulation).
    kt = np.array([k[0] for k in f_knots])
    kf = np.array([k[1] for k in f_knots])
    tracks = np.stack([np.interp(time, kt, kf[:, i]) for i in range(3)])
    k_f = int(0.03 * fs)
    tracks = np.stack([_hann_smooth(np.pad(tr, k_f, mode="edge"), k_f)[k_f:-k_f] for tr in tracks])
    high = np.array([[f * scale for f, _ in _HIGH_FORMANTS]]).T * np.ones((1, n))
    all_tracks = np.concatenate([tracks, high])
    bandwidths = np.array(list(_BANDWIDTHS) + [b for _, b in _HIGH_FORMANTS]) * np.sqrt(scale)

    # 3. F0 contour in semitones around the speaker's mean, jitter on top.
    base = speaker.f0_hz * rng.uniform(0.95, 1.05)
    st_t = np.array([k[0] for k in f0_knots])
    st_v = np.array([k[1] for k in f0_knots])
    st = np.interp(time, st_t, st_v)
    st -= np.clip((time - (end_t - 0.12)) / 0.12, 0.0, 1.0) * 2.0  # final fall
    k_st = int(0.06 * fs)
    st = _hann_smooth(np.pad(st, k_st, mode="edge"), k_st)[k_st:-k_st]
    f0 = base * 2.0 ** (st / 12.0)
    f0 *= 1.0 + speaker.jitter * _smooth_noise(rng, n, max(1, int(fs / base)))
    f0 *= 1.0 + 0.004 * _smooth_noise(rng, n, int(0.05 * fs))  # slow wobble

    # 4. Rosenberg glottal flow, differentiated (lip radiation), shimmer per cycle.
    phase = np.cumsum(f0) / fs
    frac = phase % 1.0
    cycle = phase.astype(np.int64)
    tp = 0.65 * speaker.open_quotient
    tn = speaker.open_quotient - tp
    flow = np.where(
        frac < tp,
        0.5 * (1.0 - np.cos(np.pi * frac / tp)),
        np.where(frac < tp + tn, np.cos(0.5 * np.pi * np.clip((frac - tp) / tn, 0, 1)), 0.0),
    )
    shimmer = 1.0 + speaker.shimmer * rng.standard_normal(int(cycle[-1]) + 2)
    dflow = np.diff(flow, prepend=0.0) * fs / base
    noise = rng.standard_normal(n)
    source = dflow * shimmer[cycle] * voice_env
    source += speaker.breathiness * noise * flow * voice_env * 0.3
    source += 0.25 * rng.standard_normal(n) * asp_env
    voiced = _formant_filter(source, all_tracks, bandwidths, fs)
    voiced_level = active_rms(voiced, fs)
    if voiced_level <= 0:
        raise AssertionError("formant synthesis produced silence")

    # 5. Stop release bursts: short band-passed noise with a sharp attack.
    out = voiced / voiced_level
    blen = int(round(_BURST_S * fs))
    benv = np.exp(-np.arange(blen) / (0.004 * fs))
    benv[: max(1, int(0.0005 * fs))] *= np.linspace(0.2, 1.0, max(1, int(0.0005 * fs)))
    for bt, hz, amp in bursts:
        sos = signal.butter(
            2, [0.6 * hz, min(1.6 * hz, 0.45 * fs)], "bandpass", fs=fs, output="sos"
        )
        b = signal.sosfilt(sos, rng.standard_normal(blen + 64))[64:] * benv
        b *= amp / max(1e-12, float(np.sqrt(np.mean(b**2))))
        i = int(round(bt * fs))
        m = min(blen, n - i)
        out[i : i + m] += b[:m]

    # 6. Start exactly at the first non-zero sample: that sample is the command's onset.
    nz = np.flatnonzero(np.abs(out) > 1e-9 * float(np.max(np.abs(out))))
    first, last = int(nz[0]), int(nz[-1]) + 1
    out = out[first:last]
    offset = first / fs
    out /= active_rms(out, fs)
    spans = tuple((max(0.0, a - offset), b - offset) for a, b in nuclei)
    return Utterance(out, fs, word, speaker, spans)


# --------------------------------------------------------------------------------------------
# Site noise


def synth_site_background(
    rng: np.random.Generator, n_samples: int, sample_rate: int = DEFAULT_SAMPLE_RATE
) -> np.ndarray:
    """Stationary-ish site background of unit RMS: brown + pink noise + generator hum.

    The level wanders slowly (about 2 dB standard deviation over a few seconds), as distant
    machinery comes and goes; the hum's frequency wanders by a few tenths of a percent, as a
    generator set's does under changing load.
    """
    fs = sample_rate
    n = int(n_samples)
    white = rng.standard_normal((2, n))
    brown = signal.lfilter([1.0], [1.0, -0.997], white[0])
    brown = signal.sosfilt(signal.butter(2, 25.0, "highpass", fs=fs, output="sos"), brown)
    # Paul Kellet's economy pink filter: within 0.5 dB of 1/f above ~10 Hz.
    pink = signal.lfilter(
        [0.049922035, -0.095993537, 0.050612699, -0.004408786],
        [1.0, -2.494956002, 2.017265875, -0.522189400],
        white[1],
    )
    mains = float(rng.choice([50.0, 60.0])) * (1.0 + 0.002 * rng.standard_normal())
    freq = mains * (1.0 + 0.003 * _smooth_noise(rng, n, int(2.0 * fs)))
    # Phase wrapped to [0, 2 pi) in float64, then float32: single-precision sines are many
    # times faster and still accurate to ~1e-6 rad here.
    phase = np.mod(2.0 * np.pi * np.cumsum(freq) / fs, 2.0 * np.pi).astype(np.float32)
    hum = np.zeros(n, dtype=np.float32)
    for k in range(1, 7):
        amp = np.float32(rng.uniform(0.3, 1.0) / k)
        hum += amp * np.sin(np.float32(k) * phase + np.float32(rng.uniform(0, 2 * np.pi)))
    weights = rng.dirichlet([9.0, 8.0, 3.0])  # brown, pink, hum power shares
    mix = (
        math.sqrt(weights[0]) * _unit_rms(brown)
        + math.sqrt(weights[1]) * _unit_rms(pink)
        + math.sqrt(weights[2]) * _unit_rms(hum)
    )
    level_db = 2.0 * _smooth_noise(rng, n, int(3.0 * fs))
    return _unit_rms(mix * 10.0 ** (level_db / 20.0))


def synth_impulse(rng: np.random.Generator, sample_rate: int = DEFAULT_SAMPLE_RATE) -> np.ndarray:
    """One hammer strike, peak 1: a broadband click plus 2-4 damped resonances.

    The attack is a fraction of a millisecond; the resonances (0.7-5 kHz, decay time constants
    15-60 ms) ring for a few tens of milliseconds, as steel struck by a hammer does.
    """
    fs = sample_rate
    n = int(0.3 * fs)
    t = np.arange(n) / fs
    click = rng.standard_normal(n) * np.exp(-t / rng.uniform(0.0015, 0.005))
    ring = np.zeros(n)
    for _ in range(int(rng.integers(2, 5))):
        f = math.exp(rng.uniform(math.log(700.0), math.log(5000.0)))
        tau = rng.uniform(0.015, 0.06)
        ring += (
            rng.uniform(0.3, 1.0)
            * np.sin(2 * np.pi * f * t + rng.uniform(0, 6.3))
            * np.exp(-t / tau)
        )
    x = rng.uniform(0.5, 1.5) * click / max(1e-12, np.abs(click).max()) + ring / max(
        1e-12, np.abs(ring).max()
    )
    attack = max(2, int(0.0003 * fs))
    x[:attack] *= np.linspace(0.0, 1.0, attack)
    return x / np.abs(x).max()


def synth_power_tool(
    rng: np.random.Generator, duration_s: float, sample_rate: int = DEFAULT_SAMPLE_RATE
) -> np.ndarray:
    """A drill/grinder segment of unit RMS: motor harmonics plus modulated broadband noise.

    The motor fundamental (90-240 Hz) lies in the voice F0 range on purpose; it spins up and
    down at the ends and sags a little under load, but stays far steadier than a voice.
    """
    fs = sample_rate
    n = int(round(duration_s * fs))
    t = np.arange(n) / fs
    f_motor = rng.uniform(90.0, 240.0)
    up = rng.uniform(0.2, 0.5)
    down = rng.uniform(0.3, 0.6)
    ramp = np.clip(t / up, 0.0, 1.0) * np.clip((duration_s - t) / down, 0.0, 1.0)
    ramp = np.sin(0.5 * np.pi * ramp) ** 2
    speed = (0.35 + 0.65 * ramp) * (1.0 + 0.01 * _smooth_noise(rng, n, int(0.3 * fs)))
    phase = 2.0 * np.pi * np.cumsum(f_motor * speed) / fs
    tonal = np.zeros(n)
    for k in range(1, int(min(25, 6000.0 // f_motor)) + 1):
        amp = k**-0.7 * rng.uniform(0.5, 1.5)
        tonal += amp * np.sin(k * phase + rng.uniform(0, 2 * np.pi))
    band = signal.butter(2, [800.0, min(6000.0, 0.45 * fs)], "bandpass", fs=fs, output="sos")
    hiss = signal.sosfilt(band, rng.standard_normal(n)) * (1.0 + 0.5 * np.sin(phase))
    x = _unit_rms(tonal) + rng.uniform(0.5, 1.2) * _unit_rms(hiss)
    return _unit_rms(x * ramp)


# --------------------------------------------------------------------------------------------
# The whole track


def synth_handover_audio(
    rng: np.random.Generator,
    *,
    command_s: float | None,
    duration_s: float = 60.0,
    sample_rate: int = DEFAULT_SAMPLE_RATE,
    snr_db: float = DEFAULT_SNR_DB,
    speaker: SpeakerVoice | None = None,
    word: str | None = None,
    n_impulses: int = 6,
    n_near_impulses: int = 2,
    near_gap_s: float = 0.15,
    power_tool: bool | None = None,
    background_rms: float = 0.01,
    impulse_peak_db: tuple[float, float] = (14.0, 32.0),
) -> SynthAudio:
    """A demonstration's audio track with the command starting at ``command_s``.

    ``command_s`` is rounded to the nearest sample; the returned ``command_s`` is that exact
    sample's time and is the ground truth of the label. ``command_s=None`` makes a track without
    any utterance (for testing that the detector refuses to guess).

    ``n_impulses`` hammer strikes fall anywhere outside the utterance; ``n_near_impulses`` more
    fall within 1 s of it -- before the onset by at least ``near_gap_s`` (a strike on the onset
    itself would move the truth), or after its end. Their peaks are ``impulse_peak_db`` (uniform
    range) above the background RMS. ``power_tool`` adds a 1.5-4.5 s power-tool segment at least
    1.5 s away from the utterance (``None``: with probability 1/2), 3-10 dB above the
    background. ``snr_db`` follows the definition in the module docstring. If the sum would
    exceed full scale, the whole track is scaled down (``gain``); the SNR is unaffected.
    """
    fs = int(sample_rate)
    n = int(round(duration_s * fs))
    if n <= 0:
        raise ValueError(f"duration_s must be > 0, got {duration_s}")
    if n_impulses < 0 or n_near_impulses < 0:
        raise ValueError("impulse counts must be >= 0")
    x = synth_site_background(rng, n, fs) * background_rms
    background = x.copy()

    utt: Utterance | None = None
    onset: int | None = None
    end: int | None = None
    if command_s is not None:
        utt = synth_utterance(rng, word, speaker, fs)
        onset = int(round(command_s * fs))
        end = onset + utt.waveform.shape[0]
        if onset < 0 or end > n:
            raise ValueError(
                f"command at {command_s:.3f} s with a {utt.duration_s:.2f} s utterance does not "
                f"fit in a {duration_s:.1f} s track"
            )
        ref = background[max(0, onset - fs) : min(n, onset + fs)]
        x[onset:end] += scale_to_snr(utt.waveform, ref, snr_db, fs)

    # Hammer strikes: times first (so the rng stream does not depend on the strike shapes).
    impulse_times: list[int] = []
    guard = (
        (onset - int(near_gap_s * fs), end + int(0.05 * fs))
        if onset is not None and end is not None
        else None
    )
    for _ in range(n_impulses):
        for _try in range(100):
            i = int(rng.integers(0, max(1, n - int(0.05 * fs))))
            if guard is None or not (guard[0] <= i < guard[1]):
                impulse_times.append(i)
                break
    if onset is not None and end is not None:  # guard is not None
        for _ in range(n_near_impulses):
            if rng.random() < 0.5:
                i = int(onset - rng.uniform(near_gap_s, 1.0) * fs)
            else:
                i = int(end + rng.uniform(0.05, 1.0) * fs)
            if 0 <= i < n:
                impulse_times.append(i)
    impulse_times.sort()
    for i in impulse_times:
        strike = synth_impulse(rng, fs)
        strike *= background_rms * 10.0 ** (rng.uniform(*impulse_peak_db) / 20.0)
        m = min(strike.shape[0], n - i)
        x[i : i + m] += strike[:m]

    tool_spans: list[tuple[float, float]] = []
    if power_tool is None:
        power_tool = bool(rng.random() < 0.5)
    if power_tool:
        tool_len = int(rng.uniform(1.5, 4.5) * fs)
        allowed = np.ones(max(0, n - tool_len), dtype=bool)
        if onset is not None and end is not None and allowed.size:
            lo = max(0, onset - int(1.5 * fs) - tool_len)
            allowed[lo : max(lo, end + int(1.5 * fs))] = False
        choices = np.flatnonzero(allowed[:: fs // 100]) * (fs // 100)
        if choices.size:
            s = int(choices[int(rng.integers(choices.size))])
            tool = synth_power_tool(rng, tool_len / fs, fs)
            x[s : s + tool_len] += tool * background_rms * 10.0 ** (rng.uniform(3.0, 10.0) / 20)
            tool_spans.append((s / fs, (s + tool_len) / fs))

    peak = float(np.max(np.abs(x)))
    gain = 0.98 / peak if peak > 0.98 else 1.0
    return SynthAudio(
        waveform=(x * gain).astype(np.float32),
        sample_rate=fs,
        command_s=None if onset is None else onset / fs,
        utterance_end_s=None if end is None else end / fs,
        word=None if utt is None else utt.word,
        speaker=None if utt is None else utt.speaker,
        snr_db=float(snr_db),
        impulse_times_s=tuple(i / fs for i in impulse_times),
        tool_spans_s=tuple(tool_spans),
        syllable_spans_s=()
        if utt is None or onset is None
        else tuple((onset / fs + a, onset / fs + b) for a, b in utt.syllable_spans_s),
        gain=gain,
    )
