"""Virtual handover trials (the paper's interactive test, Sections 3.2.5, 4.2, 5.3, Table 3).

Each trial is a fresh synthetic demonstration for the model's worker -- a random object of
the training plan, a random grip location on it and a random grip setting -- streamed frame
by frame in time order through the controller; the virtual robot lets go when told and the
trial stops there. Outcomes, against the demonstration's true release moment (the label
rule's: the spoken command minus the reaction time, as in training):

* ``early`` -- released more than ``tolerance_s`` before the true release moment (the grip
  was not yet firm);
* ``success`` -- released at or after it (minus the tolerance), before the recording ends;
* ``no_release`` -- no release at all.

Reaction time is the controller's time from taking the frame that triggered the release to
emitting the command (validation, inference, policy). The worker's profile, the glove and the
plan come from the generator settings stored with the training data, so trials are new
demonstrations by the same simulated person; a model trained on real recordings has no such
profile and cannot be simulated.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import Any

import numpy as np

from gripnet.catalog import OBJECTS
from gripnet.control.controller import ReleaseController, recording_frames, run_replay
from gripnet.control.setup import controller_config
from gripnet.errors import GripnetError
from gripnet.labeling.rule import LabelRule

SIM_STREAM = 11  # spawn key of trial seeds, apart from every stream the generator uses
OUTCOMES = ("early", "success", "no_release")
PAPER = {"success": 0.94, "early": 0.02, "no_release": 0.04, "reaction_ms": 0.986}


@dataclass(frozen=True)
class Trial:
    index: int
    user: str
    object: str
    location: int
    setting: str
    true_release_s: float
    released_s: float | None
    outcome: str
    reaction_ms: float | None


def _plan(model: Any) -> tuple[Any, tuple[Any, ...], Any, list[tuple[str, int]], Any]:
    from gripnet.synth.generate import make_glove
    from gripnet.synth.presets import get_preset
    from gripnet.synth.users import make_users

    data = model.manifest["training_data"]
    synth = data.get("synth")
    if not synth or "generator" not in synth:
        raise GripnetError(
            f"{model.folder}: the model was not trained on a gripnet synthetic dataset; "
            "simulated trials need the worker profile and glove of its generator"
        )
    gen = synth["generator"]
    preset = get_preset(gen["preset"], full=bool(gen.get("full")))
    users = make_users(int(gen["seed"]), preset.n_users, with_voice=False)
    glove = make_glove(int(gen["seed"]), model.layout)
    worker = data.get("worker")
    if worker is not None:
        users = tuple(u for u in users if u.name == worker)
        if not users:
            raise GripnetError(f"{model.folder}: worker {worker!r} is not a user of the generator")
    objects = sorted({(r.object, OBJECTS[r.object].n_locations) for r in preset.recordings})
    settings = sorted({r.setting for r in preset.recordings}, key=lambda s: s.name)
    return preset, users, glove, objects, settings


def simulate(
    model: Any,
    n: int = 50,
    *,
    seed: int = 0,
    tolerance_s: float = 0.5,
    period_s: float = 0.25,
    progress: Callable[[Iterable[int]], Iterable[int]] | None = None,
) -> dict[str, Any]:
    """Run ``n`` virtual trials of the loaded export ``model``; a JSON-ready summary."""
    from gripnet.synth.handover import HandoverSpec, synth_recording

    if n < 1:
        raise GripnetError(f"--n must be >= 1, got {n}")
    preset, users, glove, objects, settings = _plan(model)
    rule = LabelRule()
    cfg = controller_config(model.manifest, period_s=period_s)
    trials: list[Trial] = []
    all_latency: list[float] = []
    steps = range(n) if progress is None else progress(range(n))
    for i in steps:
        ss = np.random.SeedSequence(seed, spawn_key=(SIM_STREAM, i))
        rng = np.random.default_rng(ss.spawn(1)[0])
        user = users[int(rng.integers(len(users)))]
        obj_name, n_loc = objects[int(rng.integers(len(objects)))]
        location = int(rng.integers(n_loc))
        setting = settings[int(rng.integers(len(settings)))]
        spec = HandoverSpec(
            user=user,
            obj=OBJECTS[obj_name],
            location=location,
            setting=setting,
            duration_s=preset.duration_s,
            handover_s=preset.handover_s,
        )
        rec = synth_recording(spec, ss.spawn(2)[1], glove, with_audio=False)
        true_release = rule.release_s(float(rec.meta["truth"]["command_s"]))
        controller = ReleaseController(model, cfg)
        decisions = run_replay(
            controller,
            recording_frames(rec.frames, rec.fps),
            lambda d: None,
            stop_after_release=True,
        )
        all_latency += [d.latency_ms for d in decisions]
        released = controller.policy.release_t
        if released is None:
            outcome, reaction = "no_release", None
        else:
            outcome = "early" if released < true_release - tolerance_s else "success"
            reaction = decisions[-1].latency_ms
        trials.append(
            Trial(
                i,
                user.name,
                obj_name,
                location,
                setting.name,
                round(true_release, 4),
                released,
                outcome,
                reaction,
            )
        )
    reactions = np.array([t.reaction_ms for t in trials if t.reaction_ms is not None])
    rates = {o: sum(t.outcome == o for t in trials) / n for o in OUTCOMES}

    def pct(a: np.ndarray, q: float) -> float | None:
        return float(np.percentile(a, q)) if a.size else None

    return {
        "model": model.manifest["model"]["name"],
        "format": model.format,
        "worker": model.manifest["training_data"].get("worker"),
        "n": n,
        "seed": seed,
        "tolerance_s": tolerance_s,
        "rates": rates,
        "reaction_ms": {q: pct(reactions, float(q[1:])) for q in ("p50", "p90", "p99")}
        | {"max": float(reactions.max()) if reactions.size else None},
        "decision_latency_ms": {
            q: pct(np.asarray(all_latency), float(q[1:])) for q in ("p50", "p99")
        },
        "paper": PAPER,
        "synthetic": True,
        "trials": [t.__dict__ for t in trials],
    }
