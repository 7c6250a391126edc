"""Datasets: the folder of recordings with its manifest, the index, splits, torch datasets.

The data module that prepares a fold (synthesising and labelling on first use) is
:mod:`gripnet.pipelines.datamodule`.
"""
