"""Where the Hydra configs come from, and composing them outside ``gripnet-train``.

The configs live in the repository's top-level ``conf/`` folder; the wheel ships that folder as
the package ``gripnet.conf`` (``setup.py`` maps it), so an installed gripnet composes them with
``pkg://gripnet.conf``. A source checkout reads its own ``conf/`` instead, so that running the
code of one checkout never mixes in the configs of another one that happens to be installed
(editable installs map ``gripnet.conf`` to the checkout they were made from).
``GRIPNET_CONFIG_DIR`` names another primary folder outright. A user adds a folder of their own
configs on top with ``--config-dir DIR`` or ``hydra.searchpath=[file://DIR]``.
"""

from __future__ import annotations

import os
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import Any

CONFIG_PACKAGE = "gripnet.conf"
CONFIG_ENV = "GRIPNET_CONFIG_DIR"


def _checkout_conf() -> Path | None:
    """``conf/`` of the source checkout this package runs from, if it runs from one."""
    root = Path(__file__).resolve().parent.parent
    conf = root / "conf"
    if (root / "pyproject.toml").is_file() and (conf / "train.yaml").is_file():
        return conf
    return None


def config_path() -> str:
    """The primary config location: an absolute folder or ``pkg://gripnet.conf``."""
    env = os.environ.get(CONFIG_ENV)
    if env:
        return str(Path(env).resolve())
    conf = _checkout_conf()
    return str(conf) if conf is not None else f"pkg://{CONFIG_PACKAGE}"


@contextmanager
def initialize_configs() -> Iterator[None]:
    """Hydra's compose API set up on :func:`config_path` (clears any global Hydra state)."""
    from hydra import initialize_config_dir, initialize_config_module
    from hydra.core.global_hydra import GlobalHydra

    GlobalHydra.instance().clear()
    where = config_path()
    ctx: Any
    try:
        if where.startswith("pkg://"):
            ctx = initialize_config_module(config_module=where[len("pkg://") :], version_base="1.3")
        else:
            ctx = initialize_config_dir(config_dir=where, version_base="1.3")
        with ctx:
            yield
    finally:
        GlobalHydra.instance().clear()


def compose_train(overrides: Sequence[str] = (), *, return_hydra_config: bool = False) -> Any:
    """``conf/train.yaml`` with ``overrides`` (``hydra.searchpath=[...]`` adds user folders)."""
    from hydra import compose

    with initialize_configs():
        return compose(
            config_name="train",
            overrides=list(overrides),
            return_hydra_config=return_hydra_config,
        )


def plain_config(cfg: Any) -> Any:
    """An OmegaConf config as plain dicts and lists (interpolations resolved); else ``cfg``.

    Library code that Hydra configs reach (fold loops, curves, metrics) passes such plain
    values on, so that they pickle, print and compare like the dicts a test passes in.
    """
    from omegaconf import DictConfig, ListConfig, OmegaConf

    if isinstance(cfg, DictConfig | ListConfig):
        return OmegaConf.to_container(cfg, resolve=True)
    return cfg
