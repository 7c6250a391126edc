"""Labelling: find the spoken command, find contact onset, label recordings and datasets.

The label rule itself (events -> per-frame labels) is :mod:`gripnet.rules.labels`.
"""
