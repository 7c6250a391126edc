"""Pure rules that every layer may use: the label rule and the release policy.

- :mod:`gripnet.rules.labels`: a recording's events -> per-frame hold / release labels.
- :mod:`gripnet.rules.policy`: a stream of release probabilities -> one latched release.

They import nothing of gripnet above :mod:`gripnet.errors`, so the data, the labeller, the
controller and the offline evaluation share one implementation without importing each other.
"""
