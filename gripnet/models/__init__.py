"""The model zoo: the paper's normalised SVM and its rivals, one interface for all.

- :mod:`gripnet.models.registry`: model configs (``params._target_``) -> models, ``build_model``.
- :mod:`gripnet.models.sklearn_models`: ``NormalizedSVC``, random forest, MLP, ensembles.
- :mod:`gripnet.models.nets`: ``FrameCNN``, ``WindowGRU``, ``WindowTCN`` (torch only).
- :mod:`gripnet.models.lightning_module`: Lightning training (``fit_torch``).

Importing this package loads neither torch nor lightning; the submodules load what they need.
"""

from gripnet.models.registry import MODEL_NAMES, build_model, model_kind, model_spec

__all__ = ["MODEL_NAMES", "build_model", "model_kind", "model_spec"]
