"""Synthetic handover demonstrations that look like the paper's tactile-glove recordings.

Real glove data is scarce and private, yet every stage of gripnet (labelling, splits, models,
controller) needs recordings to run and to be tested on. This package makes them from a small
physical model rather than from noise with a step, so that the things the paper's method relies
on are present and can be checked:

* :mod:`gripnet.synth.hand` -- which of the glove's regions carry load in each Table 2 grip
  setting, how hard the hand squeezes for an object's weight, moment arm and grip diameter;
* :mod:`gripnet.synth.users` -- per-receiver traits: hand size, strength, habitual gesture,
  waiting-time distribution (the Section 5.1 means), tremor and voice;
* :mod:`gripnet.synth.handover` -- one demonstration: the timeline (no contact, light touch,
  firming up, spoken command, giver release, holding), the pressure movie and the glove's
  sensor model (noise, 1 psi quantisation, saturation, dead sensels, crosstalk);
* :mod:`gripnet.synth.closed_loop` -- a handover the controller acts on (the giver holds until
  told to let go) and the held-out world of new receivers, grip positions and gloves that
  ``gripnet simulate`` runs it in;
* :mod:`gripnet.synth.presets` -- which demonstrations a ``tiny`` or ``paper`` dataset holds;
* :mod:`gripnet.synth.generate` -- writes a whole dataset folder, deterministically by seed.

The audio track (site noise, hammer strikes, the spoken command) comes from
``gripnet.synth.audio``; it is imported only where audio is made.

Synthetic data is labelled ``synthetic: true`` in every ``meta.json``: results on it say how the
software behaves, not how well the paper's method works on people.
"""
