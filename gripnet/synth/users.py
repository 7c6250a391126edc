"""Receivers: the per-person traits that make one user's recordings differ from another's.

The paper's split by user (and its per-user waiting times, Section 5.1: 1.343 s, 0.862 s and
5.460 s) only means something if users differ in ways a model can pick up or be fooled by:

* hand size -- a bigger hand sits differently in the same glove (a constant offset of every
  contact patch) and spreads its contacts over more sensels; its wider span resists torque with
  less squeeze;
* strength -- the habitual squeeze and the safety margin a person keeps;
* habitual gesture -- everyone pinches or grasps a little in their own way; a habitual grasper's
  pinch still uses the finger middles (see :func:`gripnet.synth.hand.region_weights`);
* waiting time -- how long after the first touch the receiver says "okay": a lognormal per user
  whose mean is the paper's per-user mean (lognormal because waits are positive and skewed);
* tremor, regrip habits and how lightly the first touch lands;
* glove sessions -- each user records each Table 2 setting in a session of its own (the paper
  does not say how its recordings were grouped; we assume by setting, every object and
  location of a setting in a row). Between sessions the glove comes off and goes on again, so
  the hand sits a little differently in it (:data:`SESSION_SHIFT_SD`) and the glove's film
  buckles in other places over the flexed joints (:class:`GloveSession`); within a session
  only the way the hand takes the object changes (:data:`RECORDING_SHIFT_SD`). An unseen grip
  location is thus a recording of a known session, an unseen gesture one of an unseen session;
* glove fit -- how tightly the one glove of a dataset sits on this hand, which scales what it
  reads without contact;
* voice -- the speaker of the spoken command (``gripnet.synth.audio.SpeakerVoice``) and the
  word they habitually say.

Traits are drawn from the dataset seed, one independent stream per user index, so user ``u2`` is
the same person whether a dataset has two users or three.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, replace
from typing import Any

import numpy as np

from gripnet.catalog import (
    GESTURES,
    GRIP_SETTINGS,
    PAPER_OVERALL_WAIT_MEAN_S,
    PAPER_USER_WAIT_MEAN_S,
    GripSetting,
)

# Entropy stream that user traits are drawn from (recordings and the glove use others).
USER_STREAM = 1

MIN_WAIT_S = 0.25  # faster than a human can perceive a grip and decide to speak
MAX_WAIT_FACTOR = 3.0  # waits are capped at this multiple of a user's mean
# How differently the glove sits on the hand after it was taken off and put on again (sensels,
# rows and cols): the sensor is glued to the glove, not to the skin, so each session moves every
# patch of the hand a little on the sensor.
SESSION_SHIFT_SD = (0.8, 0.8)
# Within a session the glove stays put: between its recordings the hand only takes the object a
# little differently (sensels, both axes).
RECORDING_SHIFT_SD = 0.25
# Spread (sigma of the log) of how tightly the glove fits a hand, which scales its posture
# readings (gripnet.synth.hand.posture_reading).
GLOVE_FIT_SIGMA = 0.1


@dataclass(frozen=True)
class GloveSession:
    """One session of a user: the glove put on, a run of recordings, the glove taken off.

    ``offset`` (rows, cols sensels) is how the hand sat in the glove this time, on top of the
    user's habitual :attr:`UserProfile.glove_offset`; ``seed`` draws where the glove's film
    buckled over the flexed joints in this session (:func:`gripnet.synth.hand.posture_reading`).
    """

    offset: tuple[float, float]
    seed: int


@dataclass(frozen=True)
class UserProfile:
    """One receiver. All factors are relative to an average hand (1.0)."""

    name: str
    index: int
    hand_scale: float
    strength: float
    habitual_gesture: str
    habit_strength: float
    wait_mean_s: float
    wait_sigma: float  # shape of the lognormal waiting time (sigma of log wait)
    tremor_hz: float
    tremor_rel: float  # tremor amplitude as a fraction of the grip force
    regrip_per_min: float
    glove_offset: tuple[float, float]  # (rows, cols) sensels: how this hand sits in the glove
    touch_fraction: float  # first light touch, as a fraction of the firm habitual squeeze
    glove_fit: float = 1.0  # how tightly the glove sits: scales its posture readings
    # One per Table 2 setting, in GRIP_SETTINGS order; empty: one session for everything.
    sessions: tuple[GloveSession, ...] = ()
    voice: Any = field(default=None, compare=False)  # gripnet.synth.audio.SpeakerVoice
    command_word: str | None = None  # the word this user habitually says ("okay", ...)

    def sample_word(self, rng: np.random.Generator, words: tuple[str, ...]) -> str | None:
        """The command word of one demonstration: usually the habitual one, sometimes another."""
        if self.command_word is None or not words:
            return None
        if rng.random() < 0.8:
            return self.command_word
        return str(words[int(rng.integers(len(words)))])

    def sample_wait_s(self, rng: np.random.Generator) -> float:
        """One waiting time (first contact -> spoken command), lognormal with the user's mean."""
        mu = math.log(self.wait_mean_s) - 0.5 * self.wait_sigma**2
        wait = float(rng.lognormal(mu, self.wait_sigma))
        return float(np.clip(wait, MIN_WAIT_S, MAX_WAIT_FACTOR * self.wait_mean_s))

    def session(self, setting: GripSetting) -> GloveSession:
        """The session in which this user recorded ``setting``."""
        if not self.sessions:
            return GloveSession((0.0, 0.0), self.index)
        return self.sessions[GRIP_SETTINGS.index(setting)]

    def placement(self, setting: GripSetting) -> tuple[float, float]:
        """Where this hand sits in the glove (sensels) in the session of ``setting``."""
        dr, dc = self.session(setting).offset
        return (float(self.glove_offset[0] + dr), float(self.glove_offset[1] + dc))

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready traits (for ``meta.json`` and the dataset's ``synth.json``)."""
        d = asdict(self)
        d.pop("voice")  # asdict recursed into it; re-added below in a JSON-safe form
        d["glove_offset"] = [round(float(x), 6) for x in self.glove_offset]
        d["sessions"] = {
            g.name: {"offset": [round(float(x), 6) for x in ses.offset], "seed": int(ses.seed)}
            for g, ses in zip(GRIP_SETTINGS, self.sessions, strict=False)
        }
        voice = self.voice
        if voice is not None:
            try:
                d["voice"] = {k: _jsonable(v) for k, v in asdict(voice).items()}
            except TypeError:
                d["voice"] = repr(voice)
        return {k: (round(v, 6) if isinstance(v, float) else v) for k, v in d.items()}


def _jsonable(v: Any) -> Any:
    if isinstance(v, (np.floating, float)):
        return round(float(v), 6)
    if isinstance(v, (np.integer, int)) and not isinstance(v, bool):
        return int(v)
    if isinstance(v, (tuple, list, np.ndarray)):
        return [_jsonable(x) for x in v]
    return v


def user_name(index: int) -> str:
    """``u1``, ``u2``, ... for user index 0, 1, ..."""
    return f"u{index + 1}"


def make_user(seed: int, index: int, *, with_voice: bool = True) -> UserProfile:
    """User ``index`` of the population drawn from ``seed``.

    The first three users wait as long on average as the paper's three (Section 5.1); further
    users draw their mean around the paper's overall mean. ``with_voice`` draws a speaker voice
    from ``gripnet.synth.audio``; pass False where no audio is made.
    """
    if index < 0:
        raise ValueError(f"user index must be >= 0, got {index}")
    rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(USER_STREAM, index)))
    if index < len(PAPER_USER_WAIT_MEAN_S):
        wait_mean = PAPER_USER_WAIT_MEAN_S[index]
    else:
        wait_mean = float(PAPER_OVERALL_WAIT_MEAN_S * rng.lognormal(-0.18, 0.6))
    hand_scale = float(np.clip(rng.normal(1.0, 0.07), 0.85, 1.15))
    profile = UserProfile(
        name=user_name(index),
        index=index,
        hand_scale=hand_scale,
        strength=float(np.clip(rng.lognormal(0.0, 0.15), 0.75, 1.35)),
        habitual_gesture=str(GESTURES[int(rng.integers(len(GESTURES)))]),
        habit_strength=float(rng.uniform(0.1, 0.3)),
        wait_mean_s=float(wait_mean),
        wait_sigma=float(rng.uniform(0.3, 0.5)),
        tremor_hz=float(rng.uniform(8.5, 11.5)),
        tremor_rel=float(rng.uniform(0.006, 0.018)),
        regrip_per_min=float(rng.uniform(0.8, 2.5)),
        # A larger hand reaches further up the glove's fingers: a shared shift towards the tips
        # (up the rows of the built-in picture), plus a random sideways fit.
        glove_offset=(
            float(-4.0 * (hand_scale - 1.0) + rng.normal(0, 0.3)),
            float(rng.normal(0, 0.5)),
        ),
        touch_fraction=float(rng.uniform(0.08, 0.16)),
        glove_fit=float(rng.lognormal(0.0, GLOVE_FIT_SIGMA)),
        sessions=tuple(
            GloveSession(
                (
                    float(rng.normal(0, SESSION_SHIFT_SD[0])),
                    float(rng.normal(0, SESSION_SHIFT_SD[1])),
                ),
                int(rng.integers(0, 2**31)),
            )
            for _ in GRIP_SETTINGS
        ),
    )
    if with_voice:
        from gripnet.synth.audio import WORDS, SpeakerVoice

        voice_rng = np.random.default_rng(
            np.random.SeedSequence(seed, spawn_key=(USER_STREAM, index, 1))
        )
        profile = replace(
            profile,
            voice=SpeakerVoice.random(voice_rng),
            command_word=str(WORDS[int(voice_rng.integers(len(WORDS)))]),
        )
    return profile


def make_users(seed: int, n_users: int, *, with_voice: bool = True) -> tuple[UserProfile, ...]:
    """Users ``u1`` .. ``u{n_users}`` of the population drawn from ``seed``."""
    if n_users < 1:
        raise ValueError(f"need at least one user, got {n_users}")
    return tuple(make_user(seed, i, with_voice=with_voice) for i in range(n_users))
