"""Deployable classifiers: export with a manifest (:mod:`.export`), verified loading.

``load_classifier(path)`` is the one entry point of a deployment: it verifies the files
against the manifest's SHA-256 before deserialising anything.
"""

from gripnet.deploy.loader import DeployedClassifier, load_classifier

__all__ = ["DeployedClassifier", "load_classifier"]
