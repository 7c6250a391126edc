"""Lightning training of gripnet's torch nets: one LightningModule for every net, one fit helper.

:class:`GripLightningModule` wraps any net of :mod:`gripnet.models.nets` (windows in, one
logit per sample out) with the binary cross-entropy loss, AdamW and the logged metrics;
:func:`fit_torch` runs a seeded, deterministic ``lightning.Trainer`` with early stopping on the
validation part of the training fold, keeps the best checkpoint and gives the net back with
the best weights loaded. Lightning is imported here only (it takes seconds to import), so
sklearn-only runs, evaluation and export never pay for it.
"""

from __future__ import annotations

import math
import tempfile
import time
import warnings
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import lightning as L
import numpy as np
import torch
import torch.nn.functional as F
from lightning.pytorch.callbacks import Callback, EarlyStopping, ModelCheckpoint
from lightning.pytorch.loggers import TensorBoardLogger
from torch import Tensor, nn
from torchmetrics.classification import BinaryAccuracy

from gripnet.models.nets import predict_torch, split_batch
from gripnet.progress import on_terminal

__all__ = ["GripLightningModule", "fit_torch", "predict_torch"]


class GripLightningModule(L.LightningModule):
    """Binary hold/release training of ``net``: BCE-with-logits, AdamW, loss and accuracy logs.

    Labels are ``{0, 1}``; a label ``< 0`` marks a frame whose label is hidden (the paper's
    guess-ratio experiment, Section 3.2.4) and is left out of the loss and the accuracy.
    ``pos_weight`` multiplies the loss of release-labelled frames: > 1 pushes towards
    releasing (fewer no-releases, more early releases), < 1 towards holding (fewer early
    releases, the dangerous error), e.g. to offset class imbalance in either direction.
    Logged per epoch: ``train_loss``, ``val_loss``, ``val_acc`` (TensorBoard loss curves).
    """

    def __init__(
        self,
        net: nn.Module,
        lr: float = 1e-3,
        weight_decay: float = 1e-4,
        pos_weight: float | None = None,
    ) -> None:
        super().__init__()
        self.net = net
        self.lr = float(lr)
        self.weight_decay = float(weight_decay)
        self.pos_weight = None if pos_weight is None else float(pos_weight)
        self.save_hyperparameters(ignore=["net"])
        self.val_acc = BinaryAccuracy()

    def forward(self, x: Tensor) -> Tensor:
        return self.net(x)

    def _loss(self, batch: Any) -> tuple[Tensor, Tensor, Tensor, Tensor]:
        x, y = split_batch(batch)
        if y is None:
            raise ValueError("training and validation batches need labels: (x, y, ...)")
        logits = self.net(x.float()).reshape(-1)
        y = y.reshape(-1).to(logits.dtype)
        keep = y >= 0
        pw = None if self.pos_weight is None else logits.new_tensor(self.pos_weight)
        per_sample = F.binary_cross_entropy_with_logits(
            logits, y.clamp(min=0), pos_weight=pw, reduction="none"
        )
        n = keep.sum()
        # The mean over labelled samples; a batch with none contributes a zero loss that still
        # depends on the graph, so that the optimiser step stays well defined.
        loss = (per_sample * keep).sum() / n.clamp(min=1)
        return loss, logits, y, keep

    def training_step(self, batch: Any, batch_idx: int) -> Tensor:
        loss, _, _, keep = self._loss(batch)
        self.log(
            "train_loss",
            loss,
            on_step=False,
            on_epoch=True,
            prog_bar=True,
            batch_size=max(int(keep.sum()), 1),
        )
        return loss

    def validation_step(self, batch: Any, batch_idx: int) -> None:
        loss, logits, y, keep = self._loss(batch)
        n = int(keep.sum())
        self.log(
            "val_loss", loss, on_step=False, on_epoch=True, prog_bar=True, batch_size=max(n, 1)
        )
        if n:
            self.val_acc.update(torch.sigmoid(logits[keep]), y[keep].long())
            self.log("val_acc", self.val_acc, on_step=False, on_epoch=True, prog_bar=True)

    def predict_step(self, batch: Any, batch_idx: int, dataloader_idx: int = 0) -> Tensor:
        x, _ = split_batch(batch)
        return torch.sigmoid(self.net(x.float()))

    def configure_optimizers(self) -> torch.optim.Optimizer:
        return torch.optim.AdamW(self.parameters(), lr=self.lr, weight_decay=self.weight_decay)


class _History(Callback):
    """Per-epoch ``train_loss`` / ``val_loss`` / ``val_acc``, for reports without TensorBoard."""

    def __init__(self) -> None:
        self.rows: list[dict[str, float]] = []

    def on_train_epoch_end(self, trainer: L.Trainer, pl_module: L.LightningModule) -> None:
        row: dict[str, float] = {"epoch": float(trainer.current_epoch)}
        for key in ("train_loss", "val_loss", "val_acc"):
            if key in trainer.callback_metrics:
                row[key] = float(trainer.callback_metrics[key])
        self.rows.append(row)


def fit_torch(
    net: nn.Module,
    train_loader: Iterable[Any],
    val_loader: Iterable[Any] | None = None,
    *,
    max_epochs: int = 20,
    patience: int = 3,
    lr: float = 1e-3,
    weight_decay: float = 1e-4,
    pos_weight: float | None = None,
    seed: int = 0,
    log_dir: str | Path | None = None,
    name: str = "",
    version: str | int | None = None,
    enable_progress_bar: bool = True,
    accelerator: str = "cpu",
    devices: int | str = 1,
    deterministic: bool = True,
    min_delta: float = 0.0,
    gradient_clip_val: float | None = None,
    num_threads: int | None = None,
    **trainer_kwargs: Any,
) -> tuple[nn.Module, dict[str, Any]]:
    """Train ``net`` with a Lightning Trainer and return it with its best weights loaded.

    With ``val_loader`` (the validation part of the training fold, never the test fold):
    early stopping on ``val_loss`` after ``patience`` epochs without a ``min_delta``
    improvement, and the checkpoint with the lowest ``val_loss`` is restored at the end.
    Without it the net trains for ``max_epochs`` and keeps its last weights.

    ``log_dir``: TensorBoard event files (loss curves) and the best checkpoint go to
    ``log_dir/name/version_*``; with ``None`` nothing is logged and the checkpoint lives in a
    temporary folder that is removed afterwards.

    Seeded with ``seed_everything(seed, workers=True)`` and run with
    ``deterministic=True`` (the global ``torch.use_deterministic_algorithms`` setting is
    restored afterwards), so the same seed, data and loaders give the same weights. Build the
    net under the same seed (``registry.build_model`` does) for identical initial weights.

    ``num_threads`` caps torch's intra-op CPU threads for the run (restored afterwards): with
    several sweep jobs on a few cores, 1 thread per job is often ~10x faster than the default
    because contended OpenMP threads spin. ``trainer_kwargs`` go to ``lightning.Trainer``.

    Returns ``(net, info)``; ``info`` has ``epochs`` (trained), ``stopped_early``,
    ``best_epoch``, ``best_val_loss``, ``train_time_s``, ``history`` (one dict per epoch),
    ``log_dir`` and ``best_checkpoint`` (``None`` without ``log_dir``). The net is returned on
    the CPU in eval mode.
    """
    L.seed_everything(seed, workers=True, verbose=False)
    module = GripLightningModule(net, lr=lr, weight_decay=weight_decay, pos_weight=pos_weight)
    module.train()  # Lightning keeps the modes it is given; nets may come in eval mode
    history = _History()
    tmp = tempfile.TemporaryDirectory(prefix="gripnet-ckpt-") if log_dir is None else None
    # The Trainer switches torch.use_deterministic_algorithms on at construction: restore it.
    was_deterministic = torch.are_deterministic_algorithms_enabled()
    was_threads = torch.get_num_threads()
    if num_threads is not None:
        torch.set_num_threads(int(num_threads))
    try:
        if tmp is not None:
            logger: TensorBoardLogger | bool = False
            ckpt_dir: str | None = tmp.name
            root = tmp.name
        else:
            logger = TensorBoardLogger(save_dir=str(log_dir), name=name, version=version)
            ckpt_dir = None  # Lightning puts it under the logger's version folder
            root = str(log_dir)
        callbacks: list[Callback] = [history]
        if val_loader is not None:
            early = EarlyStopping(monitor="val_loss", patience=patience, min_delta=min_delta)
            ckpt = ModelCheckpoint(
                dirpath=ckpt_dir, monitor="val_loss", mode="min", save_top_k=1, filename="best"
            )
            callbacks += [early, ckpt]
        else:
            early = None
            ckpt = ModelCheckpoint(dirpath=ckpt_dir, save_top_k=1, filename="last")
            callbacks.append(ckpt)
        options: dict[str, Any] = {
            "num_sanity_val_steps": 0,
            "enable_model_summary": False,
            "log_every_n_steps": 1,
        }
        options.update(trainer_kwargs)
        trainer = L.Trainer(
            max_epochs=max_epochs,
            accelerator=accelerator,
            devices=devices,
            deterministic=deterministic,
            logger=logger,
            callbacks=callbacks,
            # a bar redrawn into a log file is thousands of lines of noise
            enable_progress_bar=enable_progress_bar and on_terminal(),
            enable_checkpointing=True,
            gradient_clip_val=gradient_clip_val,
            default_root_dir=root,
            **options,
        )
        start = time.perf_counter()
        with warnings.catch_warnings():
            # In-memory tensor datasets gain nothing from loader workers; the advice is noise.
            warnings.filterwarnings("ignore", message=".*does not have many workers.*")
            # Training without a validation part is a supported choice, not a mistake.
            warnings.filterwarnings("ignore", message=".*but have no `val_dataloader`.*")
            trainer.fit(module, train_dataloaders=train_loader, val_dataloaders=val_loader)
        train_time = time.perf_counter() - start
        best_path = ckpt.best_model_path or None
        if val_loader is not None and best_path:
            state = torch.load(best_path, map_location="cpu", weights_only=True)
            module.load_state_dict(state["state_dict"])
        val_losses = [r.get("val_loss", math.nan) for r in history.rows]
        best_epoch = (
            int(np.nanargmin(val_losses))
            if val_losses and not np.all(np.isnan(val_losses))
            else None
        )
        best_score = ckpt.best_model_score if val_loader is not None else None
        info: dict[str, Any] = {
            "epochs": len(history.rows),
            "stopped_early": bool(early is not None and early.stopped_epoch > 0),
            "best_epoch": best_epoch,
            "best_val_loss": None if best_score is None else float(best_score),
            "train_time_s": train_time,
            "history": history.rows,
            "log_dir": None if log_dir is None else trainer.log_dir,
            "best_checkpoint": None if log_dir is None else best_path,
        }
    finally:
        torch.use_deterministic_algorithms(was_deterministic)
        torch.set_num_threads(was_threads)
        if tmp is not None:
            tmp.cleanup()
    net = module.net.cpu().eval()
    return net, info
