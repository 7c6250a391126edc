# @package _global_
# Sensel encoder + GRU over the causal window (Lightning): step size, weight decay,
# dropout, width and the weight of release frames in the loss (< 1 favours holding, which
# the cap rewards), on unseen grip locations, under the safety gate (see hparams_search/svm.yaml).
# Minutes a trial on CPU.
defaults:
  - override /model: gru
  - override /split: location
  - override /hydra/sweeper: gripnet_optuna

hydra:
  mode: MULTIRUN
  sweeper:
    study_name: gru_location
    params:
      model.optim.lr: tag(log, interval(1.0e-4, 1.0e-2))
      model.optim.weight_decay: tag(log, interval(1.0e-6, 1.0e-2))
      model.params.dropout: interval(0.0, 0.5)
      model.params.hidden: choice(16, 32, 64)
      model.optim.pos_weight: interval(0.25, 1.0)
