"""Flows that span several stages: import then label, the training data, virtual trials.

- :mod:`gripnet.pipelines.importer`: glove files -> a recording in a dataset, labelled.
- :mod:`gripnet.pipelines.datamodule`: one fold of a saved split, synthesising and labelling
  the dataset on first use.
- :mod:`gripnet.pipelines.simulate`: closed-loop virtual handovers in a held-out world.

They sit above io, labelling, data, synth and control, which never import them.
"""
