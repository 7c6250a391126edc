# @package _global_
# Sensel encoder + causal dilated temporal convolution (Lightning): step size, weight decay,
# dropout, width and the weight of release frames in the loss (< 1 favours holding, which
# the cap rewards), on unseen grip locations, under the safety gate (see hparams_search/svm.yaml).
# Minutes a trial on CPU.
defaults:
  - override /model: tcn
  - override /split: location
  - override /hydra/sweeper: gripnet_optuna

hydra:
  mode: MULTIRUN
  sweeper:
    study_name: tcn_location
    params:
      model.optim.lr: tag(log, interval(1.0e-4, 1.0e-2))
      model.optim.weight_decay: tag(log, interval(1.0e-6, 1.0e-2))
      model.params.dropout: interval(0.0, 0.5)
      model.params.channels: choice(8, 16, 32)
      model.optim.pos_weight: interval(0.25, 1.0)
