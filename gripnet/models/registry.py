"""The model zoo by name: which models exist, what kind each is, and how to build one.

``conf/model/<name>.yaml`` holds ``name``, ``kind``, ``window: {k, stride}``, ``params`` (the
model's hyperparameters) and, for torch models, ``optim`` (training settings).
:func:`model_spec` reads and checks such a config, :func:`build_model` turns a name and its
``params`` into an unfitted sklearn estimator or a freshly initialised ``nn.Module`` for a
given :class:`~gripnet.sensors.SensorLayout` and seed. Typos in hyperparameter names fail here
with the accepted names listed, not deep inside a sweep.

torch is imported only when a torch model is built, so sklearn-only runs stay light.
"""

from __future__ import annotations

import inspect
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

from gripnet.sensors import SensorLayout

MODEL_NAMES = (
    "svm",
    "random_forest",
    "mlp",
    "ensemble",
    "pressure_sum",
    "hgb",
    "minirocket",
    "cnn",
    "gru",
    "tcn",
)
MODEL_KIND = {
    "svm": "sklearn",
    "random_forest": "sklearn",
    "mlp": "sklearn",
    "ensemble": "sklearn",
    "pressure_sum": "sklearn",
    "hgb": "sklearn",
    "minirocket": "sklearn",
    "cnn": "torch",
    "gru": "torch",
    "tcn": "torch",
}
TEMPORAL_MODELS = ("gru", "tcn")

# Training settings a torch model's ``optim`` block may hold, with their defaults.
OPTIM_DEFAULTS: dict[str, Any] = {
    "lr": 1e-3,
    "weight_decay": 1e-4,
    "max_epochs": 20,
    "patience": 3,
    "batch_size": 64,
    "pos_weight": None,
}


@dataclass(frozen=True)
class ModelSpec:
    """A checked model config: what to build (``name``, ``params``) and how to feed/train it.

    ``k`` frames spaced ``stride`` frames apart make the causal window ending at the decision
    frame t, i.e. frames ``t - (k-1)*stride, ..., t - stride, t`` (``(k-1)*stride/fps`` seconds
    of history). ``optim`` is empty for sklearn models and complete (defaults filled in) for
    torch models.
    """

    name: str
    kind: str
    params: dict[str, Any] = field(default_factory=dict)
    k: int = 1
    stride: int = 1
    optim: dict[str, Any] = field(default_factory=dict)


def _plain(obj: Any) -> Any:
    """OmegaConf containers -> plain dicts/lists (resolved), anything else unchanged."""
    try:
        from omegaconf import DictConfig, ListConfig, OmegaConf
    except ImportError:  # pragma: no cover - hydra-core is a dependency
        return obj
    if isinstance(obj, DictConfig | ListConfig):
        return OmegaConf.to_container(obj, resolve=True)
    return obj


def _check_name(name: str) -> str:
    if name not in MODEL_KIND:
        raise ValueError(f"unknown model {name!r}; known: {', '.join(MODEL_NAMES)}")
    return name


def model_kind(name: str) -> str:
    """``"sklearn"`` or ``"torch"`` for a model name."""
    return MODEL_KIND[_check_name(name)]


def model_spec(cfg: Mapping[str, Any]) -> ModelSpec:
    """Read and check a ``conf/model`` config (a dict or an OmegaConf ``DictConfig``)."""
    cfg = _plain(cfg)
    if not isinstance(cfg, Mapping) or "name" not in cfg:
        raise ValueError("a model config needs at least a 'name'")
    name = _check_name(str(cfg["name"]))
    kind = str(cfg.get("kind", MODEL_KIND[name]))
    if kind != MODEL_KIND[name]:
        raise ValueError(f"model {name!r} is a {MODEL_KIND[name]} model, config says kind={kind!r}")
    unknown = set(cfg) - {"name", "kind", "params", "window", "optim"}
    if unknown:
        raise ValueError(f"model config {name!r}: unknown keys {sorted(unknown)}")
    params = dict(cfg.get("params") or {})
    window = dict(cfg.get("window") or {})
    if set(window) - {"k", "stride"}:
        raise ValueError(f"model config {name!r}: window takes k and stride, got {sorted(window)}")
    k, stride = int(window.get("k", 1)), int(window.get("stride", 1))
    if k < 1 or stride < 1:
        raise ValueError(f"model config {name!r}: window k and stride must be >= 1")
    optim: dict[str, Any] = {}
    if kind == "torch":
        given = dict(cfg.get("optim") or {})
        extra = set(given) - set(OPTIM_DEFAULTS)
        if extra:
            raise ValueError(
                f"model config {name!r}: unknown optim keys {sorted(extra)}; "
                f"accepted: {', '.join(OPTIM_DEFAULTS)}"
            )
        optim = {**OPTIM_DEFAULTS, **given}
    elif cfg.get("optim"):
        raise ValueError(f"model config {name!r}: sklearn models take no optim block")
    _check_params(name, params)
    return ModelSpec(name=name, kind=kind, params=params, k=k, stride=stride, optim=optim)


def _target(name: str) -> tuple[Callable[..., Any], set[str]]:
    """The constructor for ``name`` and the hyperparameter names it accepts from ``params``."""
    from gripnet.models import sklearn_models as skm

    if name == "svm":
        fn: Callable[..., Any] = skm.make_svm
        accepted = set(inspect.signature(skm.NormalizedSVC).parameters)
    elif name == "random_forest":
        from sklearn.ensemble import RandomForestClassifier

        fn, accepted = skm.make_random_forest, set(RandomForestClassifier().get_params())
    elif name == "mlp":
        from sklearn.neural_network import MLPClassifier

        fn, accepted = skm.make_mlp, set(MLPClassifier().get_params())
    elif name == "ensemble":
        fn = skm.make_ensemble
        accepted = set(inspect.signature(skm.make_ensemble).parameters)
    elif name in ("pressure_sum", "minirocket"):
        fn = skm.make_pressure_sum if name == "pressure_sum" else skm.make_minirocket
        accepted = set(inspect.signature(fn).parameters)
    elif name == "hgb":
        from sklearn.ensemble import HistGradientBoostingClassifier

        fn = skm.make_hgb
        accepted = set(skm.HGB_OWN_PARAMS) | set(HistGradientBoostingClassifier().get_params())
    else:
        from gripnet.models import nets

        fn = {"cnn": nets.FrameCNN, "gru": nets.WindowGRU, "tcn": nets.WindowTCN}[name]
        accepted = set(inspect.signature(fn).parameters)
    # Set by build_model from the layout, the window and the seed, never from params.
    return fn, accepted - {"random_state", "in_shape", "mask", "k", "layout", "hp"}


def _check_params(name: str, params: Mapping[str, Any]) -> None:
    _, accepted = _target(name)
    bad = set(params) - accepted
    if bad:
        hint = " (set the run's seed instead)" if "random_state" in bad else ""
        hint += " (set window.k instead)" if "k" in bad else ""
        hint += " (the data's layout is used)" if "layout" in bad else ""
        raise ValueError(
            f"model {name!r}: unknown hyperparameters {sorted(bad)}{hint}; "
            f"accepted: {', '.join(sorted(accepted))}"
        )
    if name == "ensemble":
        for member, member_hp in (params.get("member_params") or {}).items():
            if member in ("svm", "random_forest", "mlp"):
                _check_params(member, member_hp or {})


def build_model(
    name: str,
    hp: Mapping[str, Any] | None = None,
    *,
    layout: SensorLayout,
    seed: int,
    k: int = 1,
) -> Any:
    """An unfitted sklearn estimator or a freshly initialised torch net for ``name``.

    sklearn models get ``random_state=seed`` and expect :func:`sensel_features` input
    (``k * n_sensels`` features); those that pool the sensels (``pressure_sum``, ``hgb``,
    ``minirocket``) also get the ``layout`` and the window length ``k``. Torch nets get the layout's grid shape and mask and the
    window length ``k``; their weights are initialised under ``torch.manual_seed(seed)``
    inside a forked RNG, so the same seed gives the same initial weights whatever else has
    drawn random numbers, and the global RNG is left untouched.
    """
    name = _check_name(name)
    params = dict(_plain(hp) or {})
    _check_params(name, params)
    fn, _ = _target(name)
    if MODEL_KIND[name] == "sklearn":
        if "layout" in inspect.signature(fn).parameters:
            return fn(random_state=seed, layout=layout, k=int(k), **params)
        return fn(random_state=seed, **params)
    import torch

    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(seed)
        return fn(in_shape=layout.shape, mask=layout.mask, k=int(k), **params)


def build_from_spec(spec: ModelSpec, *, layout: SensorLayout, seed: int) -> Any:
    """:func:`build_model` for a checked :class:`ModelSpec` (its params and window k)."""
    return build_model(spec.name, spec.params, layout=layout, seed=seed, k=spec.k)
