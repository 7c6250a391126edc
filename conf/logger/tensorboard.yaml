# TensorBoard event files in the run folder: `tensorboard --logdir multirun/`. The Lightning
# logger of torch fits is the one _target_ names (called with save_dir, name and version).
enabled: true
_target_: lightning.pytorch.loggers.TensorBoardLogger
