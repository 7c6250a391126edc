"""Pure rules that every layer may use: the label rule, the release policy, the window.

- :mod:`gripnet.rules.labels`: a recording's events -> per-frame hold / release labels.
- :mod:`gripnet.rules.policy`: a stream of release probabilities -> one latched release.
- :mod:`gripnet.rules.window`: which frames a decision at frame ``t`` reads.

They import nothing of gripnet above :mod:`gripnet.errors`, so the data, the labeller, the
controller and the offline evaluation share one implementation without importing each other.
"""
