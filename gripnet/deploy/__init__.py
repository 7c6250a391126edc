"""Deployable classifiers: export with a manifest (:mod:`.export`), verified loading.

``load_classifier(path)`` is the one entry point of a deployment: it verifies the files
against the manifest's SHA-256 before deserialising anything. Every export holds
``model.onnx`` (:mod:`.onnx_graph`) and a model card (:mod:`.card`); its default format runs
no pickle.
"""

from gripnet.deploy.loader import DeployedClassifier, load_classifier

__all__ = ["DeployedClassifier", "load_classifier"]
