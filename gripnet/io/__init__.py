"""Readers and writers of glove files (Tekscan ASCII, NumPy and other arrays, rosbag).

WAV audio is :mod:`gripnet.wav`, beside :mod:`gripnet.recording` that stores it; importing into
a dataset (and labelling) is :mod:`gripnet.pipelines.importer`.
"""
